"""Dec: the deconvolutional forward model of the seed paper (§3.2, "Dec"), and Dec[Joint] (§4.3), which
trains it together with the Conv3D-Latent classifier.

* Encoder: ``encoder.FrameEncoder``, each of the 3 history frames on its own.
* Dynamics (phyre-fwd's DynConcat): the 3 history feature maps stacked on channels, three 1×1 convs
  (no bias, ReLU between), added as a residual to the last history map. Rollouts are autoregressive in
  feature space: the window drops its oldest map and takes the newest prediction.
* Decoder: blocks of ConvTranspose2d(3, stride 1) → ReLU → bilinear ×2 until the input size, the last
  block without ReLU, giving 7 colour logits per pixel.
* Losses: per-pixel 7-way cross-entropy weighted by the reciprocal pixel count of each colour in the
  batch (so small objects count); Dec alone is trained on its own predictions over ``tau_prime``
  steps. Dec[Joint] adds Conv3D-Latent's binary cross-entropy on [history, rollout] features with equal
  weight and puts the pixel loss on the first 5 rolled-out steps only.
* 1f and 3f models: see ``frames.py``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from phyre_bench.constants import NUM_COLORS
from phyre_bench.render import downsample, upsample
from phyre_learning.devices import model_input, to_numpy
from phyre_learning.encoder import EncoderConfig, FrameEncoder
from phyre_learning.frames import HISTORY, first_max, history_and_future, history_from_context, one_hot
from phyre_learning.rollouts import roll

from ..interfaces import RolloutResult
from ..registry import add_learner
from .conv3d import VAL_TAU_PRIME, Conv3DHead, classifier_clip, rollout_length
from .learner import Learner


class DecDynamics(nn.Module):
    """B×3×C×h×w history features → B×C×h×w next features (residual on the last one)."""

    def __init__(self, channels: int, history: int = HISTORY):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(history * channels, channels, 1, bias=False), nn.ReLU(),
            nn.Conv2d(channels, channels, 1, bias=False), nn.ReLU(),
            nn.Conv2d(channels, channels, 1, bias=False))

    def forward(self, history):
        return history[:, -1] + self.net(history.flatten(1, 2))


class DecDecoder(nn.Module):
    """B×C×h×w features → B×7×(h·s)×(w·s) colour logits, s = 2^blocks."""

    def __init__(self, channels: int, hidden: int, upsamplings: int):
        super().__init__()
        blocks, c_in = [], channels
        for i in range(upsamplings):
            last = i == upsamplings - 1
            c_out = NUM_COLORS if last else hidden
            blocks += [nn.ConvTranspose2d(c_in, c_out, 3, 1, 1, bias=False)]
            if not last:
                blocks += [nn.ReLU()]
            blocks += [nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False)]
            c_in = c_out
        self.net = nn.Sequential(*blocks)

    def forward(self, x):
        return self.net(x)


@dataclass(frozen=True)
class DecConfig:
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    decoder_hidden: int = 64  # the paper: 256


class Dec(nn.Module):
    def __init__(self, config: DecConfig = DecConfig()):
        super().__init__()
        self.config = config
        self.encoder = FrameEncoder(config.encoder)
        channels = config.encoder.channels
        self.dynamics = DecDynamics(channels)
        self.decoder = DecDecoder(channels, config.decoder_hidden,
                                  int(math.log2(config.encoder.stride)))

    def encode(self, history: torch.Tensor) -> torch.Tensor:
        """B×3×H×W uint8 → B×3×C×h×w."""
        return self.encoder.encode_video(one_hot(history))

    def roll(self, features: torch.Tensor, steps: int) -> torch.Tensor:
        """B×3×C×h×w history features → B×steps×C×h×w predicted features."""
        return roll(self.dynamics, features, steps)

    def decode(self, features: torch.Tensor) -> torch.Tensor:
        """B×T×C×h×w → B×T×7×H×W logits."""
        return self.decoder(features.flatten(0, 1)).unflatten(0, features.shape[:2])


def pixel_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-pixel cross-entropy, each colour weighted by 1 / its pixel count in the batch's targets.

    logits B×T×7×H×W, target B×T×H×W uint8."""
    target = target.long()
    counts = torch.bincount(target.flatten(), minlength=NUM_COLORS).float()
    weights = torch.where(counts > 0, 1.0 / counts.clamp(min=1), torch.zeros_like(counts))
    return F.cross_entropy(logits.flatten(0, 1), target.flatten(0, 1), weight=weights)


def _dec_config(args: dict) -> DecConfig:
    return DecConfig(EncoderConfig(tuple(args["widths"]), args["blocks"],
                                   args.get("resnet_stem", False)), args["decoder_hidden"])


class DecLearner(Learner):
    """Dec alone: pixel loss on every rolled-out step (its own predictions feed the next step)."""

    name, kind = "dec", "forward"
    gives_latents = True
    PRESETS = {
        "cpu": {"train": {"steps": 2000, "batch": 16, "lr": 1e-3},
                "model": {"context": "3f", "tau_prime": 10, "widths": [32, 64, 64], "blocks": 1,
                          "decoder_hidden": 64}},
        "paper": {"train": {"steps": 50_000, "batch": 16, "optimizer": "sgd", "lr": 0.01,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"context": "3f", "tau_prime": 10, "widths": [64, 64, 128, 256, 512],
                            "blocks": 2, "resnet_stem": True, "decoder_hidden": 256}},
    }

    def build(self, args):
        return Dec(_dec_config(args))

    def loss(self, batch):
        history, future = history_and_future(batch["frames"], self.context, self.args["tau_prime"])
        predicted = self.net.roll(self.net.encode(history), future.shape[1])
        loss = pixel_loss(self.net.decode(predicted), future)
        return loss, {"pix": loss.item()}

    def val_rollout(self, batch):
        """→ (predicted, true) future frames at the model's resolution, for validation FPA."""
        history, future = history_and_future(batch["frames"], self.context, self.args["tau_prime"])
        rolled = self.net.roll(self.net.encode(history), future.shape[1])
        return first_max(self.net.decode(rolled), dim=2), future

    @torch.inference_mode()
    def predict(self, context: np.ndarray, tau_prime: int, frames_for: np.ndarray | None = None):
        """K×τ×256×256 simulator frames → (M×τ′×256×256 predicted frames of the M rollouts of
        ``frames_for`` (None: all K), K×(3+τ′)×C×h×w features of the history and the rollout).

        Decoding is most of a rollout's work and a latent classifier reads none of it, so only
        the rollouts asked for are decoded."""
        small = model_input(self.net, downsample(context, self.data.resolution))
        features = self._encode_history(small)
        rolled = self.net.roll(features, tau_prime)
        wanted = rolled if frames_for is None else rolled[torch.as_tensor(frames_for)]
        if tau_prime and len(wanted):
            frames = to_numpy(first_max(self.net.decode(wanted), dim=2))
        else:
            frames = np.zeros((len(wanted), tau_prime) + small.shape[2:], np.uint8)
        return upsample(frames, context.shape[-1]), to_numpy(torch.cat([features, rolled], 1))

    def _encode_history(self, small: torch.Tensor) -> torch.Tensor:
        """K×τ×R×R context → K×3×C×h×w history features. A 1f history starts with two blank
        frames, whose features (the encoder is in eval mode) are the same for every rollout:
        they are encoded once, and only the real frame per rollout is."""
        if self.context != "1f":
            return self.net.encode(history_from_context(small, self.context))
        real = self.net.encode(small[:, :1])  # K×1×C×h×w
        blank = getattr(self, "_blank", None)
        if blank is None or blank.dtype != real.dtype or blank.device != real.device:
            # Two blanks, not one: the convolutions take another code path for a batch of one,
            # whose results differ in the last bits; from two on they equal the batched ones.
            blank = self._blank = self.net.encode(torch.zeros_like(small[:1, :1]).expand(
                2, 1, *small.shape[2:]).contiguous())[0, 0]
        return torch.cat([blank.expand(len(real), HISTORY - 1, *blank.shape), real], 1)

    def rollout(self, batch):
        return RolloutResult(*self.predict(batch.context, batch.tau_prime, batch.frames_for))


class DecJointLearner(DecLearner):
    """Dec[Joint]: Dec and the Conv3D-Latent classifier trained together (seed paper §4.3): the
    classifier's cross-entropy on [history, rollout] features plus the pixel loss on the first
    ``pixel_steps`` rolled-out steps, with equal weights.

    The paper trains one model per τ′; ``tau_prime: -1`` instead draws τ′ from the paper's sweep for
    every batch, so one model serves the whole sweep (the CPU preset, to fit 2 cores)."""

    name, kind = "dec_joint", "joint"
    reads = "latents"  # as the conv3d_latent classifier
    PRESETS = {
        # cpu: 6000 steps (~16 min at ~100 samples/s on 2 cores); at 3000 validation was still rising
        "cpu": {"train": {"steps": 6000, "batch": 16, "lr": 1e-3},
                "model": {"context": "1f", "tau_prime": -1, "pixel_steps": 5, "widths": [32, 64, 64],
                          "blocks": 1, "decoder_hidden": 64, "head_layers": 4}},
        "paper": {"train": {"steps": 150_000, "batch": 64, "optimizer": "sgd", "lr": 0.0125,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"context": "1f", "tau_prime": 10, "pixel_steps": 5,
                            "widths": [64, 64, 128, 256, 512], "blocks": 2, "resnet_stem": True,
                            "decoder_hidden": 256, "head_layers": 4}},
    }

    def __init__(self, model_args: dict, data):
        super().__init__(model_args, data)
        self.head = Conv3DHead(self.net.config.encoder.channels, self.args["head_layers"])
        self._modules = nn.ModuleDict({"dec": self.net, "cls": self.head})

    @property
    def version(self) -> str:
        tau = "sweep" if self.args["tau_prime"] < 0 else self.args["tau_prime"]
        return f"{self.context}-tau{tau}-r{self.data.resolution}"

    def modules(self):
        return self._modules

    @property
    def _val_tau_prime(self) -> int:
        return VAL_TAU_PRIME if self.args["tau_prime"] < 0 else self.args["tau_prime"]

    def val_rollout(self, batch):
        history, future = history_and_future(batch["frames"], self.context, self._val_tau_prime)
        rolled = self.net.roll(self.net.encode(history), future.shape[1])
        return first_max(self.net.decode(rolled), dim=2), future

    def _features(self, frames, tau_prime):
        history, future = history_and_future(frames, self.context, tau_prime)
        features = self.net.encode(history)
        rolled = self.net.roll(features, tau_prime)
        return features, rolled, future

    def loss(self, batch):
        tau_prime = rollout_length(self.args["tau_prime"])
        features, rolled, future = self._features(batch["frames"], tau_prime)
        logits = self.head(torch.cat([features, rolled], 1))
        ce = F.binary_cross_entropy_with_logits(logits, batch["labels"])
        steps = min(self.args["pixel_steps"], tau_prime)
        pix = pixel_loss(self.net.decode(rolled[:, :steps]), future[:, :steps]) if steps else \
            ce.new_zeros(())
        return ce + pix, {"ce": ce.item(), "pix": pix.item()}

    def val_scores(self, batch):
        features, rolled, _ = self._features(batch["frames"], self._val_tau_prime)
        return torch.sigmoid(self.head(torch.cat([features, rolled], 1)))

    @torch.no_grad()
    def score(self, frames: np.ndarray, latents=None, actions=None) -> np.ndarray:
        """Scores from the forward model's features (``latents``) or, without them, from the
        encoded frames themselves (e.g. the simulator's rollouts)."""
        if latents is None:
            clip = classifier_clip(downsample(frames, self.data.resolution), self.context)
            latents = self.net.encode(model_input(self.net, clip))
        return to_numpy(torch.sigmoid(self.head(model_input(self.head, latents))))


add_learner(DecLearner, "Dec: the deconvolutional forward model (§3.2)")
add_learner(DecJointLearner, "Dec[Joint]: Dec trained with its Conv3D-Latent classifier (§4.3)",
            classifier_name="conv3d_latent")
