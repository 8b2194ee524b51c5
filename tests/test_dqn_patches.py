"""The shipped DQN scores a batch of one task's actions from the scene's features plus a patch
around each ball (phyre_models.learned.dqn.scene_features): the same bits as whole frames, with
fewer pixels through the stem and the first stage."""
import numpy as np
import pytest
import torch

from phyre_bench.taskset import load_tasks
from phyre_bench.world import initial_frame, valid_mask
from phyre_models.learned.dqn import _MARGIN, _patch_groups, scene_features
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


def test_film_in_place_while_serving_gives_the_bits_of_film_while_training(one_thread):
    """Without a gradient FiLM overwrites each stage's output (FiLMResNet.conditioned), and each
    BasicBlock its batch norms' outputs (ReLU, the shortcut's sum): the same products and sums as
    the new tensors both make while a gradient is recorded."""
    net = load_learner(DQN).net.eval()
    tasks = load_tasks()
    rng = np.random.default_rng(3)
    for task_id in sorted(tasks)[::400]:
        frames, actions = (torch.from_numpy(a) for a in _batch(tasks[task_id], rng, 40))
        with torch.enable_grad():
            training = net(frames, actions)
        assert training.requires_grad  # the out-of-place FiLM ran
        with torch.inference_mode():
            serving = net(frames, actions)
        assert torch.equal(serving, training.detach())


def test_patch_groups_pick_the_cheapest_split_of_the_sorted_patches():
    """_patch_groups against trying every split by brute force: the same batches of patches."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(0, 60))
        firsts = rng.integers(0, 30, size=(n, 2))
        spans = [((int(r), int(r + h)), (int(c), int(c + w)))
                 for (r, c), (h, w) in zip(firsts, rng.integers(0, 12, size=(n, 2)))]
        needs = [(min(32, r1 - r0 + 1 + 2 * _MARGIN), min(32, c1 - c0 + 1 + 2 * _MARGIN))
                 for (r0, r1), (c0, c1) in spans]
        order = sorted(range(n), key=lambda k: needs[k][0] * needs[k][1])

        def group(members, needs=needs):
            return (members, max(needs[k][0] for k in members), max(needs[k][1] for k in members))

        options = [[group(order)]] if n else [[]]
        options += [[group(order[:s]), group(order[s:])] for s in range(1, n)]
        costs = [sum(len(g) * h * w for g, h, w in option) for option in options]
        assert _patch_groups(spans, 32) == options[costs.index(min(costs))]
