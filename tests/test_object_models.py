"""The object-based models: IN and Tx forward models, the Tx-Cls classifier, and the renderer that
turns object states into frames. Tiny data (conftest's) and tiny models keep it fast."""
import numpy as np
import pytest
import torch

from phyre_bench.constants import TAU_PRIME_SWEEP
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate
from phyre_learning.dataset import TRAIN
from phyre_learning.training import batch_tensors, make_config, train
from phyre_models import RolloutBatch, make_classifier, make_forward_model
from phyre_models.learned.object_render import render_feature_states, render_task_states
from phyre_models.learned.object_states import (
    NOISE_STD,
    add_state_noise,
    noise_share,
    object_masks,
    state_history_and_future,
    training_windows,
    trim_objects,
)
from phyre_models.registry import learner_class, load_learner

from .conftest import TINY_DATA, TINY_OBJECT_MODELS

ACTIONS = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)


def _learner(name, data, **args):
    torch.manual_seed(0)
    return learner_class(name)({**TINY_OBJECT_MODELS[name], **args}, data.config)


def _batch(data, count=16):
    items = data.items(TRAIN)
    return batch_tensors(data, items[np.linspace(0, len(items) - 1, count).astype(int)])


@pytest.mark.parametrize("name", sorted(TINY_OBJECT_MODELS))
def test_each_loss_is_finite_and_back_propagates(name, tiny_data):
    learner = _learner(name, tiny_data)
    batch = _batch(tiny_data)
    batch["progress"] = 0.0  # noise on
    loss, parts = learner.loss(batch)
    assert torch.isfinite(loss) and loss.item() > 0
    loss.backward()
    grads = [p.grad for p in learner.modules().parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0
    learner.modules().eval()
    with torch.no_grad():
        if learner.kind == "classifier":
            scores = learner.val_scores(batch)
            assert scores.shape == (16,) and ((scores >= 0) & (scores <= 1)).all()
        else:
            predicted, truth = learner.val_rollout(batch)
            assert predicted.shape == truth.shape == (16, 10, 32, 32)
            assert predicted.dtype == truth.dtype == torch.uint8


def test_the_noise_schedule_and_where_noise_goes():
    assert noise_share(0.0) == noise_share(0.024) == 0.2
    assert noise_share(0.075) == pytest.approx(0.1)
    assert noise_share(0.125) == noise_share(0.5) == 0.0
    # 1000 clips of one dynamic ball and one static bar, and a padding row.
    ball = np.zeros(14, np.float32)
    ball[[0, 1, 2, 3, 4, 8]] = 0.5, 0.5, 0.25, 0.1, 1, 1  # red ball
    bar = np.zeros(14, np.float32)
    bar[[0, 1, 3, 5, 13]] = 0.5, 0.1, 0.5, 1, 1  # black bar
    history = torch.from_numpy(np.stack([ball, bar, np.zeros(14, np.float32)]))
    history = history.expand(1000, 3, 3, 14).contiguous()
    torch.manual_seed(0)
    noisy = add_state_noise(history, progress=0.0)
    changed = (noisy != history).any(-1)  # B×3×N
    assert not changed[:, :, 1:].any()  # static and padding rows untouched
    assert (noisy[..., 3:] == history[..., 3:]).all()  # only x, y, θ
    share = changed[:, :, 0].any(1).float().mean().item()
    assert 0.15 < share < 0.25
    shift = (noisy - history)[changed[:, :, 0].any(1)][:, :, 0, :2]
    assert shift.std().item() == pytest.approx(NOISE_STD, rel=0.15)
    assert torch.equal(add_state_noise(history, progress=0.2), history)


def test_clips_windows_and_one_frame_histories(tiny_data):
    states = trim_objects(*(_batch(tiny_data, 4)[k] for k in ("states", "num_objects")))
    history, future = state_history_and_future(states, "3f", 10)
    assert torch.equal(history, states[:, :3]) and torch.equal(future, states[:, 3:13])
    history, future = state_history_and_future(states, "1f", 5)
    assert torch.equal(history, states[:, :1].expand(-1, 3, -1, -1))
    assert torch.equal(future, states[:, 1:6])
    torch.manual_seed(0)
    window, target = training_windows(states, "3f")
    for b in range(4):  # each window is 4 consecutive states of its own clip
        start = next(s for s in range(10) if torch.equal(states[b, s:s + 3], window[b]))
        assert torch.equal(states[b, start + 3], target[b])


@pytest.mark.parametrize("name", ["in", "tx"])
def test_static_objects_never_move_and_states_stay_in_range(name, tiny_data):
    learner = _learner(name, tiny_data)
    for p in learner.modules().parameters():  # large random weights: large predicted motions
        torch.nn.init.normal_(p, std=1.0)
    states = trim_objects(*(_batch(tiny_data)[k] for k in ("states", "num_objects")))
    history = states[:, :3]
    predicted = torch.from_numpy(learner.predict_states(history.numpy(), 6))
    last = history[:, -1:].expand(-1, 6, -1, -1)  # B×6×N×14
    valid, dynamic = object_masks(history[:, -1])
    moving = dynamic[:, None].expand(-1, 6, -1)
    assert torch.equal(predicted[~moving], last[~moving])  # static (and padding) rows stay put
    assert not predicted[~valid[:, None].expand(-1, 6, -1)].any()  # padding stays padding
    moved = predicted[moving]
    assert (moved[:, :3] >= 0).all() and (moved[:, :2] <= 1).all() and (moved[:, 2] < 1).all()
    assert (moved[:, :3] != last[moving][:, :3]).any()  # dynamic objects do move
    assert torch.equal(predicted[..., 3:], last[..., 3:])  # size, shape and colour are copied


@pytest.mark.parametrize("task_id, action", [
    ("00000:000", [0.5, 0.9, 0.3]),  # balls only
    ("00003:000", [0.3, 0.9, 0.5]),  # dynamic jar and bar
    ("00008:002", [0.6, 0.9, 0.2]),  # static jar
    ("00012:000", [0.8, 0.8, 0.4]),  # static balls
])
def test_rendering_the_simulators_own_states_reproduces_its_frames(task_id, action):
    task = load_tasks()[task_id]
    run = simulate(task, action, frames=True, features=True, max_steps=6 * 60 + 1)
    assert run.frames is not None, "the test action must be valid"
    np.testing.assert_array_equal(render_task_states(task, action, run.features), run.frames)
    np.testing.assert_array_equal(render_feature_states(run.features), run.frames)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory, tiny_data, tiny_data_root):
    out = {}
    for name in TINY_OBJECT_MODELS:
        config = make_config(learner_class(name), "ball_within_template", 0, steps=2, batch=8, val_every=2,
                             checkpoint_every=2, data=TINY_DATA,
                             model_args=TINY_OBJECT_MODELS[name])
        out[name] = train(learner_class(config.model), config, tmp_path_factory.mktemp(name),
                          tiny_data_root / tiny_data.config.name, progress=False, workers=1)
    return out


def test_checkpoints_record_validation_metrics(checkpoints):
    for name, metric in (("in", "val_fpa"), ("tx", "val_fpa"), ("tx_cls", "val_auccess")):
        metrics = load_learner(checkpoints[name]).checkpoint["metrics"]
        assert 0 <= metrics[metric] <= 1 and np.isfinite(metrics["loss"])


@pytest.mark.parametrize("name", ["in", "tx"])
def test_object_checkpoints_serve_rendered_rollouts_that_tx_cls_scores(name, checkpoints):
    task = load_tasks()["00003:000"]
    context = np.stack([simulate(task, a, frames=True, max_steps=121).frames for a in ACTIONS])
    model = make_forward_model(f"{name}:{checkpoints[name]}")
    result = model.rollout(RolloutBatch(task, ACTIONS, context, tau_prime=4))
    assert result.frames.shape == (2, 4, 256, 256) and result.frames.dtype == np.uint8
    n = len(task.objects) + 1
    assert result.latents.shape == (2, 3 + 4, n, 14) and result.latents.dtype == np.float32
    for k, action in enumerate(ACTIONS):  # the history is the simulator's own states
        true = simulate(task, action, features=True, max_steps=121).features
        np.testing.assert_array_equal(result.latents[k, :3], true)
        np.testing.assert_array_equal(render_task_states(task, action, result.latents[k, :3]),
                                      context[k])
    classifier = make_classifier(f"tx_cls:{checkpoints['tx_cls']}")
    clip = np.concatenate([context, result.frames], axis=1)
    scores = classifier.score(clip, result.latents)
    assert scores.shape == (2,) and np.isfinite(scores).all()
    np.testing.assert_allclose(load_learner(checkpoints["tx_cls"]).score(clip, result.latents),
                               scores, rtol=1e-5)
    with pytest.raises(NotImplementedError, match="gives no scores"):
        model.learner.score(clip)


def test_tx_cls_refuses_frames_without_state_latents(checkpoints):
    classifier = make_classifier(f"tx_cls:{checkpoints['tx_cls']}")
    frames = np.zeros((2, 5, 256, 256), np.uint8)
    with pytest.raises(ValueError, match="object forward model"):
        classifier.score(frames)
    with pytest.raises(ValueError, match="object-state latents"):
        classifier.score(frames, np.zeros((2, 5, 8, 4, 4), np.float32))  # Dec-like feature maps
    with pytest.raises(ValueError, match="one-hot"):
        classifier.score(frames, np.full((2, 5, 3, 14), 0.5, np.float32))


def test_tx_cls_draws_a_rollout_length_per_batch(tiny_data):
    learner = _learner("tx_cls", tiny_data, tau_prime=-1)
    batch = _batch(tiny_data, 4)
    drawn = set()
    for seed in range(12):
        torch.manual_seed(seed)
        drawn.add(learner.loss(batch)[1]["tau_prime"])
    assert drawn <= set(TAU_PRIME_SWEEP) and len(drawn) > 2


def test_grouping_clips_by_token_count_changes_nothing(tiny_data):
    learner = _learner("tx_cls", tiny_data)
    learner.modules().eval()
    states = trim_objects(*(_batch(tiny_data, 40)[k] for k in ("states", "num_objects")))
    with torch.no_grad():
        grouped = learner.net(states)
        whole = learner.net._logits(states)
    torch.testing.assert_close(grouped, whole, rtol=1e-4, atol=1e-5)
