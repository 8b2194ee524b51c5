"""DQN: PHYRE's baseline agent without forward prediction (Bakhtin et al. 2019; seed paper Table 1).

A ResNet reads the initial frame (7 one-hot channels, the red ball already drawn in), and the action
(x, y, r) conditions every stage through FiLM: an MLP maps the action to a per-channel scale and shift
of the stage's output. Global average pooling and a linear layer give one logit, trained with binary
cross-entropy on balanced solved / not-solved actions. In the graph it is a classifier that needs no
rollout: run it with τ′ = 0 (e.g. the ``static`` forward model); it reads only the first frame and the
actions of the Score request.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from fwd_model_node.dataset import DataConfig
from fwd_model_node.encoder import BasicBlock
from fwd_model_node.frames import downsample, one_hot
from phyre_sim_node.constants import NUM_COLORS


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


class DQNLearner:
    name, kind = "dqn", "classifier"
    PRESETS = {
        "cpu": {"train": {"steps": 1500, "batch": 64, "lr": 1e-3},
                "model": {"widths": [32, 64, 64]}},
        "paper": {"train": {"steps": 100_000, "batch": 64, "lr": 3e-4,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"widths": [64, 128, 256, 512]}},
    }

    def __init__(self, model_args: dict, data: DataConfig):
        self.args = dict(self.PRESETS["cpu"]["model"], **model_args)
        self.data = data
        self.net = FiLMResNet(tuple(self.args["widths"]))
        self.version = f"r{data.resolution}"

    def modules(self):
        return self.net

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
        logits = self.net(torch.from_numpy(np.ascontiguousarray(first)),
                          torch.as_tensor(np.asarray(actions, np.float32)))
        return torch.sigmoid(logits).numpy()
