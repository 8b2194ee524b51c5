"""The STN forward model: connected components, the identity start, rigid warps of object pixels,
the spatial cross-entropy, and a checkpoint served as a graph backend. Tiny data and widths keep it
fast."""
import math

import numpy as np
import torch

from phyre_bench.constants import BLACK, GRAY, GREEN, PURPLE, RED, WHITE
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate
from phyre_learning.dataset import TRAIN
from phyre_learning.frames import HISTORY, history_and_future, one_hot
from phyre_learning.training import batch_tensors, make_config, train
from phyre_models import RolloutBatch, make_forward_model
from phyre_models.learned.stn import (
    MOVABLE,
    STNLearner,
    label_components,
    spatial_cross_entropy,
    split_frame,
    split_objects,
    warp_objects,
)
from phyre_models.registry import learner_class

from .conftest import TINY_DATA

TINY_MODEL = {"widths": [8, 16], "train_steps": 2}


def _blobs():
    """A 12×12 mask: a 3×3 blob, a 2×4 blob, and a single pixel touching the first at a corner."""
    mask = torch.zeros(12, 12, dtype=torch.bool)
    mask[1:4, 1:4] = True  # 9 px
    mask[4, 4] = True  # diagonal neighbour of (3, 3): same 8-connected component
    mask[8:10, 6:10] = True  # 8 px
    return mask


def test_connected_components_are_8_connected_and_ordered_by_size():
    mask = _blobs()
    labels = label_components(mask[None])[0]
    assert labels[4, 4] == labels[1, 1] == 1 * 12 + 1  # the first pixel's raster index
    assert labels[9, 9] == 8 * 12 + 6
    assert (labels[~mask] == 144).all()
    objects = split_objects(mask[None], 2)[0]
    assert objects[0].sum() == 10 and objects[0, 4, 4] and objects[0, 1, 1]
    assert objects[1].sum() == 8 and objects[1, 9, 9]
    assert not (objects[0] & objects[1]).any()


def test_extra_components_merge_into_the_last_slot_and_ties_go_by_raster_order():
    mask = _blobs()
    mask[0, 10] = True  # a third, 1-pixel object
    objects = split_objects(mask[None], 2)[0]
    assert objects[0].sum() == 10 and objects[1].sum() == 9 and objects[1, 0, 10]
    assert torch.equal(objects[0] | objects[1], mask)  # no pixel is dropped
    equal = torch.zeros(6, 6, dtype=torch.bool)
    equal[4:6, 0:2] = True
    equal[0:2, 4:6] = True  # same size, earlier in raster order: first
    first, second = split_objects(equal[None], 2)[0]
    assert first[0, 4] and second[5, 0]
    empty = split_objects(torch.zeros(1, 6, 6, dtype=torch.bool), 2)
    assert empty.shape == (1, 2, 6, 6) and not empty.any()


def test_components_match_a_breadth_first_search_on_random_masks():
    rng = np.random.default_rng(0)
    masks = rng.random((6, 9, 11)) > 0.5
    labels = label_components(torch.from_numpy(masks)).numpy()
    for mask, label in zip(masks, labels):
        expected = np.full(mask.shape, mask.size)
        for start in zip(*np.nonzero(mask)):
            if expected[start] < mask.size:
                continue
            expected[start] = start[0] * mask.shape[1] + start[1]
            todo = [start]
            while todo:
                y, x = todo.pop()
                for ny in range(max(y - 1, 0), min(y + 2, mask.shape[0])):
                    for nx in range(max(x - 1, 0), min(x + 2, mask.shape[1])):
                        if mask[ny, nx] and expected[ny, nx] == mask.size:
                            expected[ny, nx] = expected[start]
                            todo.append((ny, nx))
        np.testing.assert_array_equal(label, expected)


def test_a_pure_translation_moves_a_blob_by_whole_pixels():
    size = 16
    blob = torch.zeros(1, 1, size, size)
    blob[0, 0, 5:8, 4:6] = 1
    right, up = 3, 2
    params = torch.tensor([[[0.0, 2 * right / size, -2 * up / size]]])  # grid units: 2 = the width
    moved = warp_objects(blob, params)
    expected = torch.zeros_like(blob)
    expected[0, 0, 5 - up:8 - up, 4 + right:6 + right] = 1
    torch.testing.assert_close(moved, expected, atol=1e-5, rtol=0)


def test_rotation_pivots_on_the_object():
    bar = torch.zeros(1, 1, 15, 15)
    bar[0, 0, 10, 2:7] = 1  # horizontal, centred on (10, 4)
    moved = warp_objects(bar, torch.tensor([[[math.pi / 2, 0.0, 0.0]]]))
    expected = torch.zeros_like(bar)
    expected[0, 0, 8:13, 4] = 1  # vertical, same centre
    assert torch.equal(moved > 0.5, expected > 0.5)


def _frame():
    """A 16×16 scene: black floor, purple goal, a red block, two gray boxes and a green bar."""
    codes = torch.zeros(1, 16, 16, dtype=torch.uint8)
    codes[0, 15, :] = BLACK
    codes[0, 14, 12:] = PURPLE
    codes[0, 2:4, 2:4] = RED
    codes[0, 8:10, 1:3] = GRAY
    codes[0, 8:11, 10:13] = GRAY
    codes[0, 12, 5:9] = GREEN
    return codes


def test_objects_are_split_per_colour():
    codes = _frame()
    objects = split_frame(one_hot(codes), 2)  # 1×8×16×16: red ×2, green ×2, blue ×2, gray ×2
    assert objects.shape == (1, 2 * len(MOVABLE), 16, 16)
    sizes = objects.sum((2, 3))[0].tolist()
    assert sizes == [4, 0, 4, 0, 0, 0, 9, 4]


def test_the_identity_start_reproduces_the_last_frame_and_a_bias_moves_one_object(data):
    torch.manual_seed(0)
    learner = STNLearner(TINY_MODEL, data.config)
    learner.modules().eval()
    batch = batch_tensors(data, data.items(TRAIN)[:4])
    with torch.no_grad():
        predicted, truth = learner.val_rollout(batch)
    history, _ = history_and_future(batch["frames"], "3f", 10)
    assert predicted.shape == truth.shape == (4, 10, 32, 32) and predicted.dtype == torch.uint8
    for step in range(predicted.shape[1]):  # no motion at all: every step is the last frame
        assert torch.equal(predicted[:, step], history[:, -1])
    # The same untrained net with its last FC's bias set to shift red's first object right by 2 px.
    codes = _frame()
    history = codes[:, None].expand(1, HISTORY, 16, 16)
    with torch.no_grad():
        learner.net.localisation.fc[-1].bias[1] = 2 * 2 / 16  # transform 0 = red, x shift
        frames = learner.net.roll(history, 1).argmax(2)[0, 0]
    expected = codes[0].clone()
    expected[2:4, 2:4] = WHITE
    expected[2:4, 4:6] = RED
    assert torch.equal(frames, expected.long())


def test_spatial_cross_entropy_is_lowest_for_the_true_frame_and_back_propagates(data):
    codes = _frame()
    truth = one_hot(codes)[:, None]
    target = codes[:, None]
    shifted = one_hot(torch.roll(codes, 1, dims=2))[:, None]
    assert spatial_cross_entropy(truth, target) < spatial_cross_entropy(shifted, target)
    assert spatial_cross_entropy(truth, target) < spatial_cross_entropy(0.5 + 0 * truth, target)
    torch.manual_seed(0)
    learner = STNLearner(TINY_MODEL, data.config)
    loss, parts = learner.loss(batch_tensors(data, data.items(TRAIN)[:8]))
    assert torch.isfinite(loss) and parts["sce"] > 0
    loss.backward()
    last = learner.net.localisation.fc[-1]
    assert last.bias.grad.abs().sum() > 0 and last.weight.grad.abs().sum() > 0


def test_one_frame_context_reads_two_blank_frames(data):
    learner = STNLearner({**TINY_MODEL, "context": "1f"}, data.config)
    learner.modules().eval()
    batch = batch_tensors(data, data.items(TRAIN)[:2])
    with torch.no_grad():
        predicted, truth = learner.val_rollout(batch)
    assert torch.equal(truth, batch["frames"][:, 1:11])
    assert torch.equal(predicted[:, 0], batch["frames"][:, 0])


def test_a_trained_checkpoint_serves_rollouts(tmp_path, data, data_root):
    config = make_config(learner_class("stn"), "ball_within_template", 0, steps=2, batch=8, val_every=2,
                         checkpoint_every=2, data=TINY_DATA, model_args=TINY_MODEL)
    checkpoint = train(learner_class(config.model), config, tmp_path / "stn",
                       data_root / data.config.name, progress=False,
                       workers=1)
    payload = torch.load(checkpoint, weights_only=True)
    assert payload["step"] == 2 and "val_fpa" in payload["metrics"]
    tasks = load_tasks()
    task = tasks[sorted(tasks)[0]]
    actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)
    context = np.stack([simulate(task, a, frames=True).frames[:HISTORY] for a in actions])
    model = make_forward_model(f"stn:{checkpoint}")
    result = model.rollout(RolloutBatch(task, actions, context, tau_prime=4))
    assert result.frames.shape == (2, 4, 256, 256) and result.frames.dtype == np.uint8
    assert result.latents is None
    assert model.version.startswith("3f-r32-step2")
