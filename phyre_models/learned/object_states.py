"""What the object-based forward models (IN, Tx: seed paper §3.2 "Object-based models") and the
Tx-Cls classifier share: object-state clips, masks, the state update, the loss, the noise
augmentation, and the learner that trains, validates and serves a network mapping 3 states to the
next one.

States are ``phyre_bench.world.feature_row`` rows: x/256, y/256 of the centre of mass,
angle/(2π), diameter/256, shape one-hot (ball, bar, jar, standingsticks), colour one-hot (red …
black). Rows are the task's objects in order, then the red ball; training data pads them with
all-zero rows, which every model masks out. Static bodies are exactly the purple and black ones.

Facts from the paper (§4.1 "Training", appendix "Hyperparameters"; reference notes §1.5):

* Teacher forcing: a training sample is a clip of 4 consecutive states from the rollout; the first 3
  are the input, the 4th the target. At test time the model rolls out autoregressively, its own
  predictions replacing the oldest history state.
* Only dynamic objects move: static ones are copied; x, y are clipped to [0, 1] (the paper's hard
  tanh); the angle is predicted as a change and wrapped into [0, 1).
* The loss ignores static objects and the angle of balls (a ball looks the same at any angle). x, y
  take a squared error; the angle a wrap-aware one, (1 − cos 2πΔ) / (2π²) ≈ Δ² for a small Δ (in
  turns), the paper's "MSE of the cosine of the angle" made exact at the 0/1 seam.
* Noise (Battaglia et al. 2016): N(0, 0.014435) added to the input (x, y, θ) of dynamic objects in
  20 % of the samples for the first 2.5 % of training; the share then falls linearly to 0 at 12.5 %
  and stays off. Targets stay clean, so the model also learns to pull noisy states back.

Context modes mirror the pixel models (``frames.py``): "3f" reads seconds 0–2 and predicts from
second 3; "1f" reads second 0 only. A 1f history repeats that state three times, not blank rows as
the pixel models' blank frames: an all-zero row is padding, and a repeated state says "at rest",
which is true at t = 0.

In the graph (``ObjectForwardLearner.rollout``) object models read the *true* object states of
their history, as in the paper (its object models start from τ = 3 ground-truth states): the
simulator sends the context seconds' states with the context frames (``RolloutBatch.states``), and
the predictions are drawn from the state rows themselves (``object_render.feature_objects``). A
model serves from the messages alone: nothing here imports the simulator or the task set.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from phyre_bench.constants import BLACK, FEATURE_SIZE, PURPLE, SCENE_SIZE
from phyre_bench.render import downsample
from phyre_learning.devices import model_input, to_numpy
from phyre_learning.frames import HISTORY, history_and_future
from phyre_learning.rollouts import roll

from ..interfaces import NO_STATES, RolloutResult
from .learner import Learner
from .object_render import feature_objects, render_states

ANGLE, DIAMETER = 2, 3  # features 0, 1: x, y
SHAPE = slice(4, 8)
BALL_FEATURE = 4  # the "ball" entry of the shape one-hot
STATIC_COLOUR_FEATURES = [8 + PURPLE - 1, 8 + BLACK - 1]
MODEL_FEATURES = FEATURE_SIZE + 1  # the angle goes in as (cos, sin): no jump at a full turn

NOISE_STD = 0.014435
NOISE_SHARE = 0.2  # of the samples in a batch
NOISE_FULL_UNTIL = 0.025  # of training
NOISE_OFF_AT = 0.125


# --- clips ---------------------------------------------------------------------------------------
def object_masks(states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(…×N×14) → (real rows, dynamic rows), both …×N bool. Padding rows have no shape."""
    valid = states[..., SHAPE].sum(-1) > 0
    static = states[..., STATIC_COLOUR_FEATURES].sum(-1) > 0
    return valid, valid & ~static


def trim_objects(states: torch.Tensor, num_objects: torch.Tensor) -> torch.Tensor:
    """B×T×N×14 padded to the data set's largest scene → padded to this batch's largest only."""
    return states[:, :, :int(num_objects.max())]


def state_history(states: torch.Tensor, context: str) -> torch.Tensor:
    """B×T×N×14 (seconds 0, 1, …) → the B×3×N×14 history a model reads."""
    if context == "3f":
        if states.shape[1] < HISTORY:
            raise ValueError(f"a 3f model needs {HISTORY} history states, got {states.shape[1]}")
        return states[:, :HISTORY]
    if context == "1f":
        return states[:, :1].expand(-1, HISTORY, -1, -1)
    raise ValueError(f"context must be '1f' or '3f', got {context!r}")


def state_history_and_future(states: torch.Tensor, context: str, tau_prime: int):
    """B×T×N×14 clips → (B×3×N×14 history, B×τ′×N×14 future): ``frames.history_and_future``
    for states."""
    first_future = HISTORY if context == "3f" else 1
    return state_history(states, context), states[:, first_future:first_future + tau_prime]


def training_windows(states: torch.Tensor, context: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Teacher forcing: one random 4-state window per item → (B×3×N×14 input, B×N×14 target).

    1f models also see the windows that start before second 0 (the repeated first state)."""
    if context == "1f":
        states = torch.cat([states[:, :1], states[:, :1], states], 1)
    elif context != "3f":
        raise ValueError(f"context must be '1f' or '3f', got {context!r}")
    batch = len(states)
    # drawn from the CPU's generator (seeded per step), so every device trains on the same windows
    starts = torch.randint(states.shape[1] - HISTORY, (batch,))
    steps = (starts[:, None] + torch.arange(HISTORY + 1)).to(states.device)
    window = states[torch.arange(batch, device=states.device)[:, None], steps]
    return window[:, :HISTORY], window[:, HISTORY]


# --- model inputs and the state update -----------------------------------------------------------
def model_inputs(states: torch.Tensor) -> torch.Tensor:
    """(…×14) state rows → (…×15) network inputs: x, y, cos θ, sin θ, then features 3–13."""
    turn = 2 * math.pi * states[..., ANGLE:ANGLE + 1]
    return torch.cat([states[..., :ANGLE], torch.cos(turn), torch.sin(turn),
                      states[..., DIAMETER:]], -1)


def wrap_turns(delta: torch.Tensor) -> torch.Tensor:
    """An angle change in turns → the same change in [−0.5, 0.5)."""
    return torch.remainder(delta + 0.5, 1.0) - 0.5


def velocities(previous: torch.Tensor, current: torch.Tensor) -> torch.Tensor:
    """Two consecutive (…×N×14) states → (…×N×3) change of x, y and (wrapped) angle."""
    change = current[..., :3] - previous[..., :3]
    return torch.cat([change[..., :2], wrap_turns(change[..., 2:3])], -1)


def apply_delta(last: torch.Tensor, delta: torch.Tensor, dynamic: torch.Tensor) -> torch.Tensor:
    """B×N×14 last states, B×N×3 predicted changes → B×N×14 next states.

    x, y clipped to [0, 1], the angle wrapped into [0, 1); static and padding rows unchanged; the
    other features (size, shape, colour) never change."""
    xy = torch.clamp(last[..., :2] + delta[..., :2], 0.0, 1.0)
    turn = torch.remainder(last[..., 2:3] + delta[..., 2:3], 1.0)
    turn = torch.where(turn >= 1.0, turn - 1.0, turn)  # float rounding of a tiny negative angle
    pose = torch.where(dynamic[..., None], torch.cat([xy, turn], -1), last[..., :3])
    return torch.cat([pose, last[..., 3:]], -1)


def compact(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """B×M bool → (B×L indices of the True entries first, B×L bool of which are real), L = the
    largest count in the batch. Lets a model compute only on real (or dynamic) entries."""
    order = torch.argsort((~mask).to(torch.int8), dim=1, stable=True)
    length = int(mask.sum(1).max()) if mask.numel() else 0
    return order[:, :length], torch.arange(length, device=mask.device) < mask.sum(1, keepdim=True)


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers of the given sizes with ReLU between them (none after the last)."""
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def sinusoidal_encoding(length: int, dim: int) -> torch.Tensor:
    """length×dim sinusoidal position encoding (Vaswani et al. 2017)."""
    position = torch.arange(length, dtype=torch.float32)[:, None]
    rate = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10_000.0) / dim))
    out = torch.zeros(length, dim)
    out[:, 0::2] = torch.sin(position * rate)
    out[:, 1::2] = torch.cos(position * rate)[:, :dim // 2]
    return out


class ObjectTimeTokens:
    """The object×time tokens of B×T×N×14 clips: each dynamic object once per time step, each static
    object once (at the last step: it is the same at every step, so repeating it adds no
    information, only cost; scenes of up to 47 objects are mostly static). Padding rows give no
    token; tokens are packed to the batch's longest list, ``padding`` marks the rest."""

    def __init__(self, states: torch.Tensor):
        batch, steps, objects = states.shape[:3]
        valid, dynamic = object_masks(states[:, -1])  # B×N: static and padding never change
        last = torch.arange(steps, device=states.device) == steps - 1
        keep = valid[:, None] & (dynamic[:, None] | last[None, :, None])  # B×T×N
        self.index, real = compact(keep.flatten(1))  # B×L into the T·N (time, object) slots
        self.padding = ~real
        self.rows = torch.gather(states.flatten(1, 2), 1,
                                 self.index[..., None].expand(-1, -1, states.shape[-1]))  # B×L×14
        self.times = self.index // objects  # B×L
        self.slots, self.objects = steps * objects, objects
        self.last_step = steps - 1

    def last_step_positions(self) -> torch.Tensor:
        """B×N: where each object's token at the last time step sits in the packed list (clamped
        to a valid position for objects without one: padding rows, which callers mask)."""
        device = self.index.device
        inverse = torch.full((len(self.index), self.slots), self.index.shape[1] - 1,
                             dtype=torch.long, device=device)
        inverse.scatter_(1, self.index,
                         torch.arange(self.index.shape[1], device=device).expand_as(self.index))
        slots = self.last_step * self.objects + torch.arange(self.objects, device=device)
        return inverse[:, slots]


def token_counts(states: torch.Tensor) -> torch.Tensor:
    """B×T×N×14 clips → B: how many ``ObjectTimeTokens`` each clip gives."""
    valid, dynamic = object_masks(states[:, -1])
    return (valid & ~dynamic).sum(1) + states.shape[1] * dynamic.sum(1)


def in_token_groups(forward, states: torch.Tensor, group_size: int = 16) -> torch.Tensor:
    """``forward(states)`` on groups of clips with similar token counts, in the original order.

    Attention costs the square of a batch's longest token list; scene sizes vary from 3 to 48
    objects, so one batch-wide list would cost several times what similar-sized groups cost."""
    if len(states) <= group_size:
        return forward(states)
    order = torch.argsort(token_counts(states), stable=True)
    out = torch.cat([forward(states[chunk]) for chunk in order.split(group_size)])
    return out[torch.argsort(order)]


# --- loss and noise ------------------------------------------------------------------------------
def state_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """B×N×14 predicted and true next states → mean squared error over the dynamic objects' x, y
    and the non-ball dynamic objects' wrap-aware angle."""
    _, dynamic = object_masks(target)
    rotates = dynamic & (target[..., BALL_FEATURE] == 0)
    position = ((predicted[..., :2] - target[..., :2]) ** 2).sum(-1)  # B×N
    turn = predicted[..., ANGLE] - target[..., ANGLE]
    angle = (1 - torch.cos(2 * math.pi * turn)) / (2 * math.pi ** 2)
    total = (position * dynamic).sum() + (angle * rotates).sum()
    return total / (2 * dynamic.sum() + rotates.sum()).clamp(min=1)


def noise_share(progress: float) -> float:
    """Share of a batch's samples with noisy inputs at ``progress`` (step / steps) of training."""
    if progress < NOISE_FULL_UNTIL:
        return NOISE_SHARE
    if progress < NOISE_OFF_AT:
        return NOISE_SHARE * (NOISE_OFF_AT - progress) / (NOISE_OFF_AT - NOISE_FULL_UNTIL)
    return 0.0


def add_state_noise(history: torch.Tensor, progress: float) -> torch.Tensor:
    """B×3×N×14 input states with the schedule's noise on the (x, y, θ) of dynamic objects of a
    random ``noise_share`` of the samples (drawn from torch's generator, seeded per step)."""
    share = noise_share(progress)
    if share == 0.0:
        return history
    _, dynamic = object_masks(history[:, -1])  # B×N
    # drawn on the CPU's generator, like the training windows, then moved
    noisy = (torch.rand(len(history)) < share).to(history.device)  # B
    noise = (torch.randn(history[..., :3].shape) * NOISE_STD).to(history.device)
    pose = history[..., :3] + noise * (noisy[:, None, None, None] & dynamic[:, None, :, None])
    pose = torch.cat([pose[..., :2], torch.remainder(pose[..., 2:3], 1.0)], -1)
    return torch.cat([pose, history[..., 3:]], -1)


# --- the learner ---------------------------------------------------------------------------------
def history_from_states(states: np.ndarray | None, context: str) -> np.ndarray:
    """A batch's K×τ×N×14 context states → the K×3×N×14 history a model reads."""
    if states is None:
        raise ValueError(NO_STATES)
    return state_history(torch.from_numpy(np.ascontiguousarray(states)), context).numpy()


class ObjectForwardLearner(Learner):
    """Training and serving for a network ``step``: B×3×N×14 history → B×N×14 next states.

    Subclasses set ``name``, ``PRESETS`` and ``build(args)``."""

    kind = "forward"
    gives_latents = True  # the history and rolled-out object states
    reads_states = True  # rolls out from RolloutBatch.states, the context's object states
    frame_size = SCENE_SIZE  # predictions are drawn from states at 256 px (FPA compares them there)

    @property
    def version(self) -> str:
        return f"{self.context}-objects"

    def loss(self, batch):
        states = trim_objects(batch["states"], batch["num_objects"])
        history, target = training_windows(states, self.context)
        progress = float(batch.get("progress", 1.0))  # the train loop's step / steps
        history = add_state_noise(history, progress)
        loss = state_loss(self.net(history), target)
        return loss, {"l2": loss.item(), "noise_share": noise_share(progress)}

    @torch.no_grad()  # rendering needs numpy; nothing back-propagates through it
    def val_rollout(self, batch):
        """→ (predicted, true) future frames at the data's resolution: predicted states rendered
        at 256×256 (geometry read from the state rows) and down-sampled like the data."""
        tau_prime = self.args["tau_prime"]
        states = trim_objects(batch["states"], batch["num_objects"])
        history, future = state_history_and_future(states, self.context, tau_prime)
        predicted = to_numpy(roll(self.net, history, future.shape[1]))
        _, true_frames = history_and_future(batch["frames"], self.context, tau_prime)
        frames = [downsample(render_states(feature_objects(h[-1]), p), self.data.resolution)
                  for h, p in zip(to_numpy(history), predicted)]
        return torch.from_numpy(np.stack(frames)).to(true_frames.device), true_frames

    @torch.no_grad()
    def predict_states(self, history: np.ndarray, tau_prime: int) -> np.ndarray:
        """K×3×N×14 history → K×τ′×N×14 predicted states."""
        return to_numpy(roll(self.net, model_input(self.net, history, torch.float32), tau_prime))

    def rollout(self, batch):
        """A ``RolloutBatch`` → K×τ′×256×256 rendered predictions, and as latents the
        K×(3+τ′)×N×14 float32 states of the history and the rollout, which Tx-Cls scores. The
        history is the batch's ``states`` (the true object states of the context seconds), not
        the context frames; each prediction is drawn with the geometry its last history rows give."""
        history = history_from_states(batch.states, self.context)
        predicted = self.predict_states(history, batch.tau_prime)
        wanted = range(len(predicted)) if batch.frames_for is None else batch.frames_for
        frames = [render_states(feature_objects(history[i, -1]), predicted[i]) for i in wanted]
        size = batch.context.shape[-1]  # predictions come back at the context's size
        frames = downsample(np.stack(frames), size) if frames else \
            np.zeros((0, batch.tau_prime, size, size), np.uint8)
        return RolloutResult(frames, np.concatenate([history, predicted], 1).astype(np.float32))
