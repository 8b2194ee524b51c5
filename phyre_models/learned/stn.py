"""STN: the spatial-transformer forward model of the seed paper (§3.2, "Pixel-based models",
"Spatial transformer networks"; hyper-parameters in Appendix "Hyperparameters"), after phyre-fwd's
``DynSTNPixelChannelsDetBg`` (reference notes §1.4). It moves pixels, not features.

* Objects: the movable colour channels [red, green, blue, gray] of the 7-channel one-hot frame are
  each split into up to ``objects_per_channel`` = 2 connected components ("split_conn_comp=2"), so
  there are n = 4 × 2 = 8 rigid objects, each with its own transform. Components are labelled here
  (8-connected, ``label_components``) and ordered by size, largest first (ties: the one whose first
  pixel comes first in raster order). A channel with more components than slots merges the smaller
  ones into its last slot, so no pixel is ever dropped and the identity transform reproduces the
  frame exactly.
* Localisation network: the encoder features (``encoder.FrameEncoder``) of the 3 history frames
  stacked on channels → two 3×3 convs with ReLU (8n, then 10n channels) → spatial mean →
  FC 10n → 32n → 3n: an angle and an x/y shift per object ("rot-trans-only"). The last FC starts at
  zero, so an untrained model predicts the identity transform (no motion).
* Warp: each object's mask in the last frame is moved with bilinear ``grid_sample``. The rotation
  pivots on the object's centroid (phyre-fwd rotates about the image centre; pivoting on the object
  keeps the angle from also shifting it, so angle and shift stay independent). An object's pixels
  in a channel are summed and clamped to [0, 1].
* Background: the channels that never move (purple, black) are copied from the last frame and the
  white background is recomputed as 1 − Σ (other channels), clamped to [0, 1]. No decoder: the
  soft 7-channel map *is* the prediction; its argmax gives the colour codes.
* Autoregression: the soft map is re-encoded for the next step's window, and its objects for the
  next step come from its argmax (the components of each colour), carrying the soft values of their
  1-pixel fringe along (see ``split_frame``).
* Loss: the spatial cross-entropy (reference §1.8, ``_per_channel_spatial_softmax`` with
  ``gt_dist=True``) on each of the first ``train_steps`` (≤ ``tau_prime``) rolled-out steps: the
  model is trained on its own predictions (the paper's appendix trains STN teacher-forced on one
  step; here gradients flow through the whole rollout). See ``spatial_cross_entropy`` for why the
  log-softmax is taken of the probability map itself.
* 1f and 3f models: see ``frames.py``. Optimisation (paper): Adam at lr 5e-5, batch 16.
* Latents: ``rollout`` returns none. STN's features come from its own encoder, so a latent
  classifier trained on another model (e.g. Dec[Joint]'s Conv3D-Latent) would misread them; without
  latents every classifier scores the predicted frames themselves.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from phyre_bench.constants import BLACK, BLUE, GRAY, GREEN, NUM_COLORS, PURPLE, RED, WHITE
from phyre_bench.render import downsample, upsample
from phyre_learning.devices import model_input, to_numpy
from phyre_learning.encoder import EncoderConfig, FrameEncoder
from phyre_learning.frames import HISTORY, first_max, history_and_future, history_from_context, one_hot

from ..interfaces import RolloutResult
from ..registry import add_learner
from .learner import Learner

MOVABLE = (RED, GREEN, BLUE, GRAY)  # channels whose objects get a transform ("movable_only")
STATIC = (PURPLE, BLACK)  # copied from the last frame; WHITE is recomputed as the remainder


# --- connected components ------------------------------------------------------------------------

@torch.no_grad()
def label_components(masks: torch.Tensor) -> torch.Tensor:
    """N×H×W bool → N×H×W int64: every foreground pixel labelled with the raster index of its
    8-connected component's first pixel; background pixels get H·W.

    8-connectivity because at low resolution the nearest-neighbour down-sampling of a thin tilted
    bar leaves pixels that touch only at corners; 4-connectivity would break such a bar apart.
    Min-label propagation over each 3×3 neighbourhood with pointer jumping (a pixel adopts its
    label's label), so it converges in far fewer sweeps than the largest component's diameter;
    images drop out of the sweeps once settled (empty ones never enter)."""
    n, h, w = masks.shape
    size = h * w
    out = torch.full((n, h, w), size, dtype=torch.long, device=masks.device)
    active = masks.flatten(1).any(1).nonzero()[:, 0]  # images still changing
    foreground = masks[active].reshape(-1, size)
    # invariant: a pixel's label is a pixel of the same component, never after the pixel itself
    labels = torch.where(foreground, torch.arange(size, device=masks.device), size)
    # background pixels point at an extra last entry that holds the background value, so pointer
    # jumping needs neither clamping nor masking
    sentinel = torch.full((len(active), 1), size, device=masks.device)
    while len(active):
        # 3×3 minimum, separably (rows, then columns), with the background value as padding
        grid = F.pad(labels.view(-1, h, w), (1, 1, 1, 1), value=size)
        rows = torch.minimum(torch.minimum(grid[:, :, :-2], grid[:, :, 1:-1]), grid[:, :, 2:])
        square = torch.minimum(torch.minimum(rows[:, :-2], rows[:, 1:-1]), rows[:, 2:])
        spread = torch.cat([torch.where(foreground, square.reshape(-1, size), size), sentinel], 1)
        for _ in range(2):  # pointer jumping: follow each label to the label it points at
            spread = spread.gather(1, spread)
        spread = spread[:, :size]
        settled = (spread == labels).all(1)
        if settled.any():
            out[active[settled]] = spread[settled].view(-1, h, w)
            moving = ~settled
            active, foreground = active[moving], foreground[moving]
            spread, sentinel = spread[moving], sentinel[moving]
        labels = spread
    return out


@torch.no_grad()
def split_objects(masks: torch.Tensor, slots: int) -> torch.Tensor:
    """N×H×W bool → N×slots×H×W bool: the ``slots`` largest connected components, largest first
    (equal sizes: first pixel in raster order first); empty slots are all False. Components beyond
    the last slot are merged into it, so the slots together always cover the whole mask."""
    n, h, w = masks.shape
    size = h * w
    labels = label_components(masks).view(n, size)
    counts = torch.zeros(n, size + 1, dtype=torch.long, device=masks.device).scatter_add_(
        1, labels, torch.ones_like(labels))[:, :size]  # N×HW: pixels per component label
    # one sortable key per component: size first, then the earlier first pixel
    first = size - 1 - torch.arange(size, device=masks.device)
    key = torch.where(counts > 0, counts * size + first, -1)
    top = key.topk(min(slots, size), dim=1)  # N×slots
    chosen = top.indices.masked_fill(top.values < 0, -1)  # −1: empty slot
    objects = labels[:, None, :] == chosen[:, :, None]  # N×slots×HW
    leftover = masks.reshape(n, size) & ~objects.any(1)
    objects[:, -1] |= leftover
    return objects.view(n, -1, h, w)


def dilate(maps: torch.Tensor) -> torch.Tensor:
    """(…)×H×W maps ≥ 0 → their 3×3 maximum (separable slices: many times faster than max_pool2d
    on CPU)."""
    padded = F.pad(maps, (1, 1, 1, 1))
    rows = torch.maximum(torch.maximum(padded[..., :-2], padded[..., 1:-1]), padded[..., 2:])
    return torch.maximum(torch.maximum(rows[..., :-2, :], rows[..., 1:-1, :]), rows[..., 2:, :])


def split_frame(frame: torch.Tensor, slots: int) -> torch.Tensor:
    """B×7×H×W soft frame → B×(4·slots)×H×W object maps (channel-major: red's slots, green's, …).

    The components come from the frame's argmax; each object carries the frame's soft values of its
    colour within one pixel of its component, so the sub-pixel blur a bilinear warp leaves at an
    object's edge moves on with it instead of eroding the object step after step. Fringe pixels
    near two objects of a colour go to the larger one (8-connected components are never adjacent,
    so no component pixel is taken from its own object)."""
    b, _, h, w = frame.shape
    codes = frame.detach().permute(0, 2, 3, 1).contiguous().argmax(-1)  # B×H×W (channel-last
    # argmax: several times faster than reducing the strided channel axis)
    masks = torch.stack([codes == c for c in MOVABLE], 1)  # B×4×H×W
    objects = split_objects(masks.flatten(0, 1), slots).float()  # (B·4)×slots×H×W
    reach = dilate(objects)  # each object's 1-pixel fringe included
    taken = torch.cumsum(reach, 1) - reach  # dilations of the larger objects before it
    owned = (reach * (taken == 0)).view(b, len(MOVABLE), slots, h, w)
    return (frame[:, list(MOVABLE), None] * owned).flatten(1, 2)


def clamp_unit(x: torch.Tensor) -> torch.Tensor:
    """x clamped to [0, 1], with gradient 1 on the closed interval. torch.clamp passes no gradient
    at exactly 0 or 1, which is where every pixel of an identity warp of a hard mask lies: an
    untrained STN would then get no gradient at all."""
    return torch.where((x >= 0) & (x <= 1), x, x.clamp(0, 1).detach())


# --- transforms ---------------------------------------------------------------------------------

def warp_objects(objects: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
    """Move each object rigidly. objects B×n×H×W in [0, 1]; params B×n×3 = (angle in radians,
    x shift, y shift), shifts in grid_sample's normalised units (2 = the image width). Rotation
    pivots on the object's centroid. → B×n×H×W."""
    b, n, h, w = objects.shape
    # pixel centres in grid_sample's coordinates (align_corners=False)
    xs = (2 * torch.arange(w, dtype=objects.dtype, device=objects.device) + 1) / w - 1
    ys = (2 * torch.arange(h, dtype=objects.dtype, device=objects.device) + 1) / h - 1
    with torch.no_grad():  # the pivot is a choice of parametrisation, not something to learn
        mass = objects.sum((2, 3))  # B×n
        centroid = torch.stack([(objects.sum(2) * xs).sum(-1), (objects.sum(3) * ys).sum(-1)],
                               -1) / mass.clamp(min=1e-6)[..., None]  # B×n×2 (x, y)
    angle, shift = params[..., 0], params[..., 1:]
    cos, sin = torch.cos(angle), torch.sin(angle)
    # The object moves by p' = R(p − c) + c + t; grid_sample reads, for each output pixel p', the
    # input at the inverse p = Rᵀ(p' − c − t) + c = Rᵀp' + (c − Rᵀ(c + t)).
    inverse = torch.stack([torch.stack([cos, sin], -1),
                           torch.stack([-sin, cos], -1)], -2)  # B×n×2×2: Rᵀ
    offset = centroid - (inverse @ (centroid + shift)[..., None])[..., 0]  # B×n×2
    theta = torch.cat([inverse, offset[..., None]], -1).flatten(0, 1)  # (B·n)×2×3
    flat = objects.flatten(0, 1)  # (B·n)×H×W
    # Only objects that exist are warped (most slots are empty: a scene has few objects per colour).
    present = (mass.flatten() > 1e-6).nonzero()[:, 0]
    if not len(present):
        return torch.zeros_like(objects)
    grid = F.affine_grid(theta[present], (len(present), 1, h, w), align_corners=False)
    moved = F.grid_sample(flat[present, None], grid, mode="bilinear", padding_mode="zeros",
                          align_corners=False)[:, 0]  # P×H×W
    return flat.new_zeros(flat.shape).index_copy(0, present, moved).view(b, n, h, w)


class Localisation(nn.Module):
    """B×3×C×h×w history features → B×n×3 (angle, x shift, y shift) per object."""

    def __init__(self, channels: int, transforms: int, history: int = HISTORY):
        super().__init__()
        n = transforms
        self.transforms = n
        self.convs = nn.Sequential(
            nn.Conv2d(history * channels, 8 * n, 3, 1, 1), nn.ReLU(),
            nn.Conv2d(8 * n, 10 * n, 3, 1, 1), nn.ReLU())
        self.fc = nn.Sequential(nn.Linear(10 * n, 32 * n), nn.ReLU(), nn.Linear(32 * n, 3 * n))
        nn.init.zeros_(self.fc[-1].weight)  # start from the identity transform: no motion
        nn.init.zeros_(self.fc[-1].bias)

    def forward(self, history):
        pooled = self.convs(history.flatten(1, 2)).mean((2, 3))  # B×10n
        return self.fc(pooled).view(-1, self.transforms, 3)


# --- the model ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class STNConfig:
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    objects_per_channel: int = 2  # phyre-fwd's split_conn_comp

    @property
    def transforms(self) -> int:
        return len(MOVABLE) * self.objects_per_channel


class STN(nn.Module):
    def __init__(self, config: STNConfig = STNConfig()):
        super().__init__()
        self.config = config
        self.encoder = FrameEncoder(config.encoder)  # takes soft 7-channel maps as well as one-hot
        self.localisation = Localisation(config.encoder.channels, config.transforms)

    def encode(self, frames: torch.Tensor) -> torch.Tensor:
        """B×T×7×H×W float maps → B×T×C×h×w."""
        return self.encoder.encode_video(frames)

    def step(self, window: torch.Tensor, last: torch.Tensor) -> torch.Tensor:
        """window B×3×C×h×w features of the history, last B×7×H×W its last frame → B×7×H×W next
        frame (soft, in [0, 1])."""
        objects = split_frame(last, self.config.objects_per_channel)  # B×n×H×W
        moved = warp_objects(objects, self.localisation(window))  # B×n×H×W
        per_colour = clamp_unit(moved.unflatten(1, (len(MOVABLE), -1)).sum(2))  # B×4×H×W
        channels = [None] * NUM_COLORS
        for i, colour in enumerate(MOVABLE):
            channels[colour] = per_colour[:, i]
        for colour in STATIC:
            channels[colour] = last[:, colour]
        channels[WHITE] = clamp_unit(1 - sum(channels[c] for c in range(NUM_COLORS) if c != WHITE))
        return torch.stack(channels, 1)

    def roll(self, history: torch.Tensor, steps: int) -> torch.Tensor:
        """B×3×H×W uint8 history → B×steps×7×H×W predicted soft frames."""
        last = one_hot(history[:, -1])  # B×7×H×W
        window = self.encode(one_hot(history))  # B×3×C×h×w
        out = []
        for i in range(steps):
            last = self.step(window, last)
            out.append(last)
            if i + 1 < steps:  # the last prediction needs no features
                window = torch.cat([window[:, 1:], self.encode(last[:, None])], 1)
        if not out:
            return last.new_zeros((len(history), 0) + last.shape[1:])
        return torch.stack(out, 1)


def spatial_cross_entropy(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-channel spatial cross-entropy (reference §1.8, gt_dist=True).

    predicted B×T×7×H×W probability maps in [0, 1]; target B×T×H×W uint8 colour codes. For each
    channel present in the target frame, the H×W map is one distribution: the target is the softmax
    of its one-hot map over space, the prediction the log-softmax over space of the probability map
    itself; the loss is −Σ target·log prediction, averaged over the present channels, then over
    frames and batch.

    Why the log-softmax of the probabilities and not of log p or logit p: with a softened target
    (softmax of a 0/1 map), softmax(x) = softmax(one-hot) holds exactly when x = one-hot + const, so
    the loss is minimal at p = the true frame, which the [0, 1] map can reach. With x = log p the
    minimum would be p ∝ exp(one-hot) (background left at 1/e), with x = logit p the odds ratio
    would be fixed at e: both reward smearing objects over the frame. The value includes the
    target's entropy (≈ log H·W), so a perfect prediction does not reach 0; and as the softened
    target is close to uniform (at 64 px an object holds a few % of its mass), the differences
    between predictions are small: Adam's scale-free steps suit it."""
    truth = one_hot(target).flatten(3)  # B×T×7×HW
    present = truth.amax(-1) > 0  # B×T×7
    log_pred = F.log_softmax(predicted.flatten(3), -1)
    per_channel = -(F.softmax(truth, -1) * log_pred).sum(-1)  # B×T×7
    per_frame = (per_channel * present).sum(-1) / present.sum(-1).clamp(min=1)  # B×T
    return per_frame.mean()


def _stn_config(args: dict) -> STNConfig:
    return STNConfig(EncoderConfig(tuple(args["widths"]), args["blocks"],
                                   args.get("resnet_stem", False)), args["objects_per_channel"])


class STNLearner(Learner):
    """STN trained on its own predictions: spatial cross-entropy on the first ``train_steps``
    rolled-out steps."""

    name, kind = "stn", "forward"
    PRESETS = {
        # cpu: Adam at 1e-3 (not the paper's 5e-5) so a few thousand steps can move the transforms,
        # and the loss on the first 3 rolled-out steps only: one core then trains ≈ 65 samples/s at
        # 64 px (4 steps: ≈ 49/s, all 10: ≈ 20/s); validation still rolls out tau_prime steps.
        "cpu": {"train": {"steps": 2000, "batch": 16, "optimizer": "adam", "lr": 1e-3},
                "model": {"context": "3f", "tau_prime": 10, "train_steps": 3,
                          "widths": [16, 32, 32], "blocks": 1, "objects_per_channel": 2}},
        "paper": {"train": {"steps": 100_000, "batch": 16, "optimizer": "adam", "lr": 5e-5,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"context": "3f", "tau_prime": 10, "train_steps": 10,
                            "widths": [64, 64, 128, 256, 512], "blocks": 2, "resnet_stem": True,
                            "objects_per_channel": 2}},
    }

    def build(self, args):
        return STN(_stn_config(args))

    def loss(self, batch):
        steps = min(self.args["train_steps"], self.args["tau_prime"])
        history, future = history_and_future(batch["frames"], self.context, steps)
        predicted = self.net.roll(history, future.shape[1])  # B×τ′×7×H×W
        loss = spatial_cross_entropy(predicted, future)
        return loss, {"sce": loss.item()}

    def val_rollout(self, batch):
        """→ (predicted, true) future frames at the data's resolution, for validation FPA."""
        history, future = history_and_future(batch["frames"], self.context, self.args["tau_prime"])
        predicted = self.net.roll(history, future.shape[1])
        return first_max(predicted, dim=2), future

    @torch.inference_mode()
    def predict(self, context: np.ndarray, tau_prime: int, frames_for: np.ndarray | None = None):
        """K×τ×256×256 simulator frames → (M×τ′×256×256 predicted frames of the rollouts of
        ``frames_for`` (None: all K), None: see the module docstring for why STN hands on no
        latents)."""
        small = model_input(self.net, downsample(context, self.data.resolution))
        predicted = self.net.roll(history_from_context(small, self.context), tau_prime)
        if frames_for is not None:
            predicted = predicted[torch.as_tensor(frames_for)]
        frames = to_numpy(first_max(predicted, dim=2)) if tau_prime else \
            np.zeros((len(predicted), 0) + small.shape[2:], np.uint8)
        return upsample(frames, context.shape[-1]), None

    def rollout(self, batch):
        return RolloutResult(*self.predict(batch.context, batch.tau_prime, batch.frames_for))


add_learner(STNLearner, "STN: objects moved by predicted spatial transforms (§3.2)")
