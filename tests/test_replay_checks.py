"""`phyre-ros replay` refuses a log it cannot score as the run scored it (phyre_ros/offline.py)."""
import numpy as np
import pytest

from phyre_models import ModelSpec
from phyre_msgs.msg import RolloutRecord
from phyre_ros.offline import check_replayable
from ros_glue import convert


def _record(model: str, predicted: bool, latents: bool) -> RolloutRecord:
    rec = RolloutRecord(task_id="00000:000", model=model, tau=1, tau_prime=2,
                        context=convert.frames_to_msg(np.zeros((1, 8, 8), np.uint8)))
    if predicted:
        rec.predicted = convert.frames_to_msg(np.zeros((2, 8, 8), np.uint8))
    if latents:
        rec.latents, rec.latent_shape = convert.latents_to_msg(np.zeros((5, 4), np.float32))
    return rec


def test_a_frame_classifier_needs_every_rollouts_predicted_frames():
    touch = ModelSpec("touch")
    check_replayable([_record("oracle", True, False)] * 3, touch)
    with pytest.raises(ValueError, match="touch scores predicted frames.*2 of 3.*--all-frames"):
        check_replayable([_record("dec_joint", True, False)] + [_record("dec_joint", False, False)] * 2,
                         touch)


def test_a_latent_classifier_needs_the_latents_of_a_model_that_gives_them():
    latent = ModelSpec("conv3d_latent", "unused.pt")
    check_replayable([_record("dec_joint", False, True)] * 2, latent)
    with pytest.raises(ValueError, match="latents.*2 of 2.*--record-latents"):
        check_replayable([_record("dec_joint", True, False)] * 2, latent)
    # The oracle gives no latents: its rollouts were scored on frames, and are again.
    check_replayable([_record("oracle", True, False)] * 2, latent)
    with pytest.raises(ValueError, match="--all-frames"):
        check_replayable([_record("oracle", False, False)], latent)


def test_the_first_frame_is_enough_for_dqn():
    check_replayable([_record("dec_joint", False, False)], ModelSpec("dqn", "unused.pt"))


@pytest.mark.parametrize("all_frames,fwd,classifier,made,recorded", [
    (False, "oracle", "touch", "all", None),  # the node's default: the FPA samples' frames
    (True, "oracle", "touch", "all", "all"),
    (False, "dec_joint:checkpoints/dec_joint_within_f0.pt",
     "conv3d_latent:checkpoints/dec_joint_within_f0.pt", "sampled", None),
    (True, "dec_joint:checkpoints/dec_joint_within_f0.pt",
     "conv3d_latent:checkpoints/dec_joint_within_f0.pt", "all", "all")])
def test_all_frames_makes_and_records_every_rollouts_frames(all_frames, fwd, classifier, made,
                                                            recorded):
    from phyre_ros.graph import DEFAULT_CONFIG, frames_policy, graph_overrides
    from phyre_ros.launch import load_graph_config
    specs = load_graph_config(DEFAULT_CONFIG, graph_overrides(ModelSpec.parse(fwd),
                                                              ModelSpec.parse(classifier)))
    frames_policy(specs, all_frames)
    search = next(s for s in specs if s.kind == "search").params
    assert search["predicted_frames"] == made
    assert search.get("record_frames") == recorded
