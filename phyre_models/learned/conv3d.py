"""The Conv3D classifiers of the seed paper (§3.3): a stack of 3-D convolutions over a rollout.

* **Conv3D-Latent**: the head alone, on a forward model's feature maps (history + rolled-out
  features). It is trained jointly with Dec (``phyre_models.learned.dec.DecJointLearner``).
* **Conv3D-Pixel**: each frame (7 one-hot channels) first goes through its own ResNet trunk
  (``phyre_learning.encoder``), then through the same head. Trained on the simulator's frames, it
  scores any forward model's pixel rollouts (and object-model rollouts rendered to pixels): the paper's
  "pixel classifier" behind Fig. 2 (simulator rollouts) and Fig. 3.

The head (phyre-fwd's Conv3dClassifier): 4 Conv3d layers (kernel 3, stride 2, no bias, ReLU between,
none after the last), the mean over time, height and width, and a linear layer to one logit.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from phyre_bench.constants import TAU_PRIME_SWEEP
from phyre_bench.render import downsample
from phyre_learning.devices import model_input, to_numpy
from phyre_learning.encoder import EncoderConfig, FrameEncoder
from phyre_learning.frames import HISTORY, history_and_future, one_hot

from ..registry import add_learner
from .learner import Learner

VAL_TAU_PRIME = 10  # what models trained on the whole sweep are validated at


class Conv3DHead(nn.Module):
    """B×T×C×h×w → B logits."""

    def __init__(self, channels: int, layers: int = 4):
        super().__init__()
        blocks = []
        for i in range(layers):
            blocks.append(nn.Conv3d(channels, channels, 3, 2, 1, bias=False))
            if i < layers - 1:
                blocks.append(nn.ReLU())
        self.net = nn.Sequential(*blocks)
        self.out = nn.Linear(channels, 1)

    def forward(self, features):
        y = self.net(features.transpose(1, 2))  # Conv3d wants B×C×T×h×w
        return self.out(y.mean(dim=(2, 3, 4))).squeeze(1)


def rollout_length(tau_prime: int) -> int:
    """A fixed τ′, or (tau_prime < 0) one drawn from the paper's sweep, so one model serves all.

    Drawn from torch's generator, which training seeds per step."""
    if tau_prime >= 0:
        return tau_prime
    return TAU_PRIME_SWEEP[int(torch.randint(len(TAU_PRIME_SWEEP), ()))]


def classifier_clip(frames: np.ndarray, context: str) -> np.ndarray:
    """Frames a classifier node receives (K×(τ+τ′)×H×W: τ context frames, then the rollout) → the
    clip the model reads: 1f models get two blank frames in front."""
    if context == "1f":
        blank = np.zeros_like(frames[:, :HISTORY - 1])
        return np.concatenate([blank, frames], axis=1)
    return frames


class Conv3DPixel(nn.Module):
    def __init__(self, encoder: EncoderConfig, layers: int = 4):
        super().__init__()
        self.encoder = FrameEncoder(encoder)
        self.head = Conv3DHead(encoder.channels, layers)

    def forward(self, clip):
        """B×T×H×W uint8 → B logits."""
        return self.head(self.encoder.encode_video(one_hot(clip)))


class Conv3DPixelLearner(Learner):
    """Conv3D-Pixel trained on the simulator's own rollouts (ground-truth frames)."""

    name, kind = "conv3d_pixel", "classifier"
    PRESETS = {
        "cpu": {"train": {"steps": 1500, "batch": 32, "lr": 1e-3},
                "model": {"context": "1f", "tau_prime": -1, "widths": [16, 32, 32], "blocks": 1}},
        "paper": {"train": {"steps": 150_000, "batch": 64, "optimizer": "sgd", "lr": 0.0125,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"context": "1f", "tau_prime": 10, "widths": [64, 64, 128, 256, 512],
                            "blocks": 2, "resnet_stem": True}},
    }

    def build(self, args):
        return Conv3DPixel(EncoderConfig(tuple(args["widths"]), args["blocks"],
                                         args.get("resnet_stem", False)))

    def _clip(self, frames: torch.Tensor, tau_prime: int) -> torch.Tensor:
        history, future = history_and_future(frames, self.context, tau_prime)
        return torch.cat([history, future], 1)

    def loss(self, batch):
        tau_prime = rollout_length(self.args["tau_prime"])
        logits = self.net(self._clip(batch["frames"], tau_prime))
        loss = F.binary_cross_entropy_with_logits(logits, batch["labels"])
        return loss, {"ce": loss.item(), "tau_prime": tau_prime}

    def val_scores(self, batch):
        tau_prime = VAL_TAU_PRIME if self.args["tau_prime"] < 0 else self.args["tau_prime"]
        return torch.sigmoid(self.net(self._clip(batch["frames"], tau_prime)))

    def score(self, frames: np.ndarray, latents=None, actions=None) -> np.ndarray:
        return self.score_prefixes(frames, latents, actions, [frames.shape[1]])[0]

    @torch.no_grad()
    def score_prefixes(self, frames: np.ndarray, latents, actions, lengths) -> np.ndarray:
        """P×K: the trunk encodes each frame alone, so a prefix's features are the first ones of
        the whole clip's; encode once and run only the head per prefix."""
        clip = classifier_clip(downsample(frames, self.data.resolution), self.context)
        blanks = clip.shape[1] - frames.shape[1]
        features = self.net.encoder.encode_video(one_hot(model_input(self.net, clip)))
        return np.stack([to_numpy(torch.sigmoid(self.net.head(features[:, :blanks + n])))
                         for n in lengths])


add_learner(Conv3DPixelLearner, "Conv3D-Pixel: a 3-D CNN over rollout frames (§3.3)")
