"""DQN: PHYRE's baseline agent without forward prediction (Bakhtin et al. 2019; seed paper Table 1).

A ResNet reads the initial frame (7 one-hot channels, the red ball already drawn in), and the action
(x, y, r) conditions every stage through FiLM: an MLP maps the action to a per-channel scale and shift
of the stage's output. Global average pooling and a linear layer give one logit, trained with binary
cross-entropy on balanced solved / not-solved actions. In the graph it is a classifier that needs no
rollout: run it with τ′ = 0 (e.g. the ``static`` forward model); it reads only the first frame and the
actions of the Score request.

Like PHYRE's DQN it trains on the action cache itself rather than on the shared rollout set: every
batch draws training tasks (those with a solving cached action) and, for each, a solving or a failing
cached action, half and half, and renders the first frame with that ball. Needing no simulation, it
sees all 1,000 cached actions of every training task instead of the 16 the forward models get.

Serving scores a batch of one task's actions. Their frames differ only where each ball is drawn, and
the stem and first stage come before any FiLM, so ``scene_features`` computes them once on the
scene and again only on a patch around each ball (exactly the same numbers: see its docstring).
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from phyre_bench.constants import NOT_SOLVED, NUM_COLORS, RED, SOLVED
from phyre_bench.render import downsample
from phyre_learning.dataset import TRAIN, DataConfig, TrainingData
from phyre_learning.devices import model_input, to_numpy
from phyre_learning.encoder import BasicBlock
from phyre_learning.frames import one_hot

from ..registry import add_learner
from .learner import Learner


class FiLMResNet(nn.Module):
    """(B×H×W uint8 frame, B×3 action) → B logits."""

    def __init__(self, widths=(32, 64, 64), action_hidden: int = 64):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(NUM_COLORS, widths[0], 3, 2, 1, bias=False),
                                  nn.BatchNorm2d(widths[0]), nn.ReLU())
        self.stages = nn.ModuleList()
        c_in = widths[0]
        for i, width in enumerate(widths):
            self.stages.append(BasicBlock(c_in, width, 2 if i > 0 else 1))
            c_in = width
        self.action_net = nn.Sequential(nn.Linear(3, action_hidden), nn.ReLU(),
                                        nn.Linear(action_hidden, 2 * sum(widths)))
        self.widths = widths
        self.out = nn.Linear(widths[-1], 1)

    def forward(self, frame, action):
        return self.conditioned(self.frame_features(frame), action)

    def frame_features(self, frame):
        """B×H×W uint8 → B×C×H/2×W/2: the stem and the first stage, the part that sees no action."""
        return self.stages[0](self.stem(one_hot(frame)))

    def conditioned(self, features, action):
        """frame_features and the actions → logits: FiLM after every stage. Where no gradient
        is recorded (serving), FiLM overwrites each stage's output, ``features`` among them: the
        same products and sums without two new B×C×H×W tensors per stage."""
        film = self.action_net(action).split([2 * w for w in self.widths], dim=1)
        x = features
        for i, (stage, params) in enumerate(zip(self.stages, film)):
            scale, shift = params.chunk(2, dim=1)
            x = x if i == 0 else stage(x)
            if torch.is_grad_enabled():
                x = x * (1 + scale[:, :, None, None]) + shift[:, :, None, None]
            else:
                x = x.mul_(1 + scale[:, :, None, None]).add_(shift[:, :, None, None])
        return self.out(x.mean(dim=(2, 3))).squeeze(1)


# How far a change in the input reaches in frame_features: its output row o reads input rows
# 2o - 5 … 2o + 5 (stem: 3×3 at stride 2; first stage: two 3×3 convs), and an output computed on a
# patch is right only 3 rows in from a side of the patch that is not the frame's edge.
_REACH, _MARGIN = 5, 3
WHOLE_FRAMES_ABOVE = 0.6  # a batch whose patches cover more of the frame runs on the whole frames


def shared_background(frames: np.ndarray) -> np.ndarray:
    """The scene under a batch of one task's frames: the first frame with its red ball's pixels
    taken from frames whose ball is elsewhere (PHYRE draws only the action's ball red)."""
    scene = frames[0].copy()
    hole = scene == RED
    for frame in frames[1:]:
        if not hole.any():
            break
        fill = hole & (frame != RED)
        scene[fill] = frame[fill]
        hole &= ~fill
    return scene


def _changed_outputs(changed: np.ndarray, size: int) -> tuple[int, int] | None:
    """Input rows (or columns) that differ from the scene → (first, last) output row they reach."""
    where = np.flatnonzero(changed)
    if not len(where):
        return None
    return max(0, -((_REACH - where[0]) // 2)), min(size - 1, (where[-1] + _REACH) // 2)


def _patch_start(first: int, length: int, size: int) -> int:
    return min(max(first - _MARGIN, 0), size - length)


def scene_features(net: FiLMResNet, frames: np.ndarray) -> torch.Tensor:
    """``net.frame_features`` of B frames of one task (B×H×W uint8), bit for bit, computed on the
    scene once and, for each frame, on a patch around what differs from it: the ball and a margin,
    a fifth to a third of the frame. Patches go through the same layers in batches of at least two
    (oneDNN picks another kernel for a batch of one, whose sums round differently);
    ``tests/test_dqn_patches.py`` checks the result against the whole frames'."""
    frames = np.ascontiguousarray(frames)
    b, height, width = frames.shape
    if height != width or height % 2:
        return net.frame_features(model_input(net, frames))
    scene = shared_background(frames)
    size = height // 2  # frame_features' side
    spans = []  # per frame: ((first, last) output row, (first, last) output column) or None
    for changed in frames != scene:
        rows = _changed_outputs(changed.any(axis=1), size)
        spans.append(None if rows is None else (rows, _changed_outputs(changed.any(axis=0), size)))
    todo = [i for i, span in enumerate(spans) if span is not None]
    groups = _patch_groups([spans[i] for i in todo], size)
    if sum(len(g) * h * w for g, h, w in groups) > WHOLE_FRAMES_ABOVE * len(todo) * size * size:
        return net.frame_features(model_input(net, frames))  # patches would save little
    features = net.frame_features(model_input(net, np.stack([scene, scene])))
    # In the memory layout the whole frames' features have (channels last, from one_hot), which
    # decides the kernels of the stages after.
    layout = torch.channels_last if features.is_contiguous(memory_format=torch.channels_last) \
        else torch.contiguous_format
    out = features[:1].expand(b, -1, -1, -1).clone(memory_format=layout)
    for group, ph, pw in groups:
        members = [todo[k] for k in group]
        starts = [(_patch_start(spans[i][0][0], ph, size), _patch_start(spans[i][1][0], pw, size))
                  for i in members]
        patches = np.stack([frames[i, 2 * r:2 * (r + ph), 2 * c:2 * (c + pw)]
                            for i, (r, c) in zip(members, starts)])
        if len(patches) == 1:
            patches = np.concatenate([patches, patches])
        computed = net.frame_features(model_input(net, patches))
        for k, (i, (r, c)) in enumerate(zip(members, starts)):
            top, left = (0 if r == 0 else _MARGIN), (0 if c == 0 else _MARGIN)
            bottom = ph if r + ph == size else ph - _MARGIN
            right = pw if c + pw == size else pw - _MARGIN
            out[i, :, r + top:r + bottom, c + left:c + right] = computed[k, :, top:bottom, left:right]
    return out


def _patch_groups(spans: list, size: int) -> list[tuple[list[int], int, int]]:
    """Split the frames' spans into at most two batches of patches, small and large balls, where
    that costs fewer pixels: [(indices into spans, patch height, patch width)]. A patch reads its
    span plus a margin on each side; a batch shares its largest. (Two batches ran the patches 15 %
    faster than one on the shipped DQN; a third call costs more than its pixels save.)"""
    needs = [(min(size, rows[1] - rows[0] + 1 + 2 * _MARGIN),
              min(size, cols[1] - cols[0] + 1 + 2 * _MARGIN)) for rows, cols in spans]
    order = sorted(range(len(needs)), key=lambda k: needs[k][0] * needs[k][1])
    if not order:
        return []
    # the largest patch height and width of order[:n] (before[n]) and of order[n:] (after[n])
    before, after = [(0, 0)], [(0, 0)]
    for k in order:
        before.append((max(before[-1][0], needs[k][0]), max(before[-1][1], needs[k][1])))
    for k in reversed(order):
        after.append((max(after[-1][0], needs[k][0]), max(after[-1][1], needs[k][1])))
    after.reverse()
    n = len(order)
    best = [(order, *before[n])]
    cost = n * before[n][0] * before[n][1]
    for split in range(1, n):
        split_cost = split * before[split][0] * before[split][1] + \
            (n - split) * after[split][0] * after[split][1]
        if split_cost < cost:
            best = [(order[:split], *before[split]), (order[split:], *after[split])]
            cost = split_cost
    return best


class DQNLearner(Learner):
    """PHYRE's DQN: the first frame and the action, no forward prediction."""

    name, kind = "dqn", "classifier"
    reads = "first_frame"
    PRESETS = {
        # cpu: 3000 steps of 64 see ~190k of the ~1.5M cached (task, action) pairs, ~8 min on 2 cores
        "cpu": {"train": {"steps": 3000, "batch": 64, "lr": 1e-3},
                "model": {"widths": [32, 64, 64]}},
        "paper": {"train": {"steps": 100_000, "batch": 64, "lr": 3e-4,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"widths": [64, 128, 256, 512]}},
    }

    def __init__(self, model_args: dict, data: DataConfig):
        super().__init__(model_args, data)
        self._pool = None  # (training task ids, their solving and failing cache rows), on first use

    def build(self, args):
        return FiLMResNet(tuple(args["widths"]))

    def train_batch(self, data: TrainingData, rng: np.random.Generator, size: int,
                    items: np.ndarray) -> dict:
        """A balanced batch of (first frame, cached action, solved) from the training tasks; the
        shared set's ``items`` are not used. Training draws its first frames from the simulator,
        imported here: serving scores the frames it is sent and needs no simulator."""
        from phyre_bench.cache import ActionCache
        from phyre_bench.taskset import load_tasks
        from phyre_bench.world import initial_frame

        if self._pool is None:
            cache = ActionCache.load(data.config.cache)
            ids = [t for t, split in zip(data.task_ids, data.splits) if split == TRAIN]
            statuses = [cache.statuses_for(t) for t in ids]
            self._pool = (cache.actions, ids, [np.flatnonzero(s == SOLVED) for s in statuses],
                          [np.flatnonzero(s == NOT_SOLVED) for s in statuses])
        cached_actions, ids, solving, failing = self._pool
        tasks = load_tasks()
        labels = np.arange(size) < size // 2  # first half solving
        frames, actions = [], []
        for label, task in zip(labels, rng.integers(len(ids), size=size)):
            action = cached_actions[rng.choice((solving if label else failing)[task])]
            frames.append(initial_frame(tasks[ids[task]], action))
            actions.append(action)
        small = downsample(np.stack(frames), data.config.resolution)  # size×r×r
        return {"frames": torch.from_numpy(small[:, None]),
                "actions": torch.from_numpy(np.stack(actions).astype(np.float32)),
                "labels": torch.from_numpy(labels.astype(np.float32))}

    def loss(self, batch):
        logits = self.net(batch["frames"][:, 0], batch["actions"])
        loss = F.binary_cross_entropy_with_logits(logits, batch["labels"])
        return loss, {"ce": loss.item()}

    def val_scores(self, batch):
        return torch.sigmoid(self.net(batch["frames"][:, 0], batch["actions"]))

    @torch.no_grad()
    def score(self, frames: np.ndarray, latents=None, actions=None) -> np.ndarray:
        if actions is None or len(actions) != len(frames):
            raise ValueError("dqn scores (frame, action) pairs: the request must carry the actions")
        first = downsample(np.ascontiguousarray(frames[:, 0]), self.data.resolution)
        logits = self.net.conditioned(scene_features(self.net, first),
                                      model_input(self.net, np.asarray(actions, np.float32)))
        return to_numpy(torch.sigmoid(logits))


add_learner(DQNLearner, "DQN: PHYRE's baseline, the first frame and the action (Table 1)")
