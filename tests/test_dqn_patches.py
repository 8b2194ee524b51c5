"""The shipped DQN scores a batch of one task's actions from the scene's features plus a patch
around each ball (phyre_models.learned.dqn.scene_features): the same bits as whole frames, with
fewer pixels through the stem and the first stage."""
import numpy as np
import pytest
import torch

from phyre_bench.taskset import load_tasks
from phyre_bench.world import initial_frame, valid_mask
from phyre_models.learned.dqn import scene_features
from phyre_models.registry import load_learner

DQN = "checkpoints/dqn_within_f0.pt"


def _batch(task, rng, n, extra=()):
    actions = rng.random((6 * n + 20, 3))
    actions = np.concatenate([np.asarray(extra, float).reshape(-1, 3),
                              actions[valid_mask(task, actions)]])[:n]
    actions = actions[valid_mask(task, actions)]
    return np.stack([initial_frame(task, a, 64) for a in actions]), actions.astype(np.float32)


@pytest.fixture
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as every node runs
    yield
    torch.set_num_threads(threads)


def test_patched_features_and_scores_are_bit_identical_to_whole_frames(one_thread):
    learner = load_learner(DQN)
    net = learner.net.eval()
    tasks = load_tasks()
    rng = np.random.default_rng(7)
    stem_inputs = []
    hook = net.stem.register_forward_hook(lambda module, args, out: stem_inputs.append(args[0].shape))
    corners = [(0.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.5)]  # balls at edges
    cases = []
    for task_id in sorted(tasks)[::167]:
        task = tasks[task_id]
        for n, extra in ((50, corners), (50, ()), (2, ()), (1, ())):
            cases.append(_batch(task, rng, n, extra))
        frames, actions = cases[-3]
        cases.append((np.stack([frames[0]] * 3), np.stack([actions[0]] * 3)))  # nothing differs
    mixed = [_batch(tasks[t], rng, 3) for t in sorted(tasks)[1:3]]  # two tasks in one batch
    cases.append(tuple(np.concatenate(parts) for parts in zip(*mixed)))
    patched_batches = 0
    with torch.inference_mode():
        for frames, actions in cases:
            whole = net.frame_features(torch.from_numpy(frames))
            stem_inputs.clear()
            patched = scene_features(net, frames)
            # The patches are what goes through the stem, not the whole frames (but the scene).
            patched_batches += len(frames) >= 40 and stem_inputs[0][0] == 2 and all(
                shape[-1] < 64 for shape in stem_inputs[1:])
            assert torch.equal(patched, whole)
            assert torch.equal(net.conditioned(patched, torch.from_numpy(actions)),
                               net(torch.from_numpy(frames), torch.from_numpy(actions)))
            assert np.array_equal(learner.score(frames[:, None], actions=actions),
                                  torch.sigmoid(net(torch.from_numpy(frames),
                                                    torch.from_numpy(actions))).numpy())
    hook.remove()
    assert patched_batches >= 25
