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
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from phyre_bench.constants import NOT_SOLVED, NUM_COLORS, SOLVED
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
        film = self.action_net(action).split([2 * w for w in self.widths], dim=1)
        x = self.stem(one_hot(frame))
        for stage, params in zip(self.stages, film):
            scale, shift = params.chunk(2, dim=1)
            x = stage(x) * (1 + scale[:, :, None, None]) + shift[:, :, None, None]
        return self.out(x.mean(dim=(2, 3))).squeeze(1)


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
        logits = self.net(model_input(self.net, first),
                          model_input(self.net, np.asarray(actions, np.float32)))
        return to_numpy(torch.sigmoid(logits))


add_learner(DQNLearner, "DQN: PHYRE's baseline, the first frame and the action (Table 1)")
