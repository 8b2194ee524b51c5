"""What every model backend is: a forward model (a batch of context frames in, predicted future
frames out) or a classifier (rollouts in, scores out), and the ``NAME[:CHECKPOINT]`` that names one.

Frames are 1 fps colour codes. A batch holds K rollouts of one task: the task, the K actions, and the
first τ frames of each rollout as the simulator rendered them (K×τ×H×W). A forward model returns
K×τ′×H×W predicted frames (and, for learned models, latents). A classifier scores K rollouts
(context + predicted frames, the latents, the actions). No torch here: the nodes that serve only the
simulator or the touch classifier never load it.

Object models (IN, Tx) roll out from the object states of the context seconds, which the simulator
sends with the context frames: a batch's ``states`` (K×τ×N×14 float32, ``World.features`` rows at
1 fps, padded with the last second like the frames). Such a model needs nothing else: not the
task, not the simulator. Other models ignore them; a batch without them is refused by object models.

Frames nobody reads are not made. A batch's ``frames_for`` lists the rollouts whose predicted frames
the caller wants (None: all of them); a classifier that ``reads`` latents scores the rest from the
latents alone, so a learned model skips decoding them (more than half its work).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from phyre_bench.constants import FEATURE_SIZE, NUM_COLORS, SCENE_SIZE
from phyre_bench.creator import Task


@dataclass(frozen=True)
class ModelSpec:
    """A backend as the user names it: ``NAME`` or ``NAME:CHECKPOINT`` (a file or run directory)."""

    name: str
    checkpoint: str = ""

    @classmethod
    def parse(cls, text: str) -> ModelSpec:
        name, _, checkpoint = text.strip().partition(":")
        if not name:
            raise ValueError(f"{text!r} names no model: write NAME or NAME:CHECKPOINT")
        return cls(name, checkpoint)

    def __str__(self) -> str:
        return f"{self.name}:{self.checkpoint}" if self.checkpoint else self.name


@dataclass
class RolloutBatch:
    task: Task | None  # None: a server without the task set (object models read no task)
    actions: np.ndarray  # K×3 in [0,1]
    context: np.ndarray  # K×τ×H×W uint8, the first τ frames at 1 fps
    tau_prime: int  # seconds to predict
    frames_for: np.ndarray | None = None  # indices of the rollouts whose frames to return; None: all
    # K×τ×N×14 float32 object states of the context seconds (rows: the task's objects, then the
    # red ball), padded with the last second like the context; None: not sent
    states: np.ndarray | None = None

    def __post_init__(self):
        self.actions = np.asarray(self.actions, dtype=np.float32).reshape(-1, 3)
        self.context = np.asarray(self.context, dtype=np.uint8)
        if self.context.ndim != 4 or len(self.context) != len(self.actions):
            raise ValueError(f"context must be K×τ×H×W for K={len(self.actions)} actions, "
                             f"got shape {self.context.shape}")
        if self.context.shape[1] < 1:
            raise ValueError("at least one context frame is needed")
        if self.tau_prime < 0:
            raise ValueError("tau_prime must be >= 0")
        if self.frames_for is not None:
            self.frames_for = np.asarray(self.frames_for, dtype=np.int64).reshape(-1)
            if len(self.frames_for) and not (0 <= self.frames_for.min()
                                             and self.frames_for.max() < len(self.actions)):
                raise ValueError(f"frames_for must index the {len(self.actions)} actions")
        if self.states is not None:
            self.states = np.asarray(self.states, dtype=np.float32)
            want = (len(self.actions), self.context.shape[1])
            if self.states.ndim != 4 or self.states.shape[:2] != want or \
                    self.states.shape[3] != FEATURE_SIZE or self.states.shape[2] < 1:
                raise ValueError(f"states must be K×τ×N×{FEATURE_SIZE} for K={want[0]} actions and "
                                 f"τ={want[1]} context frames, got shape {self.states.shape}")

    def wanted(self, per_action: np.ndarray) -> np.ndarray:
        """The rows of a K×… array that ``frames_for`` asks for."""
        return per_action if self.frames_for is None else per_action[self.frames_for]


@dataclass
class RolloutResult:
    frames: np.ndarray  # K×τ′×H×W uint8, or M×τ′×H×W for the M rollouts of ``frames_for``
    latents: np.ndarray | None = None  # K×… float32 (every rollout), learned models only


class ForwardModel(Protocol):
    name: str
    version: str

    def rollout(self, batch: RolloutBatch) -> RolloutResult: ...


# The frame side in px a model works at (its ``frame_size``): a number, or FOLLOWS_INPUT (it takes
# frames of any size and keeps their size), or AT_DATA_RESOLUTION (a learned model: the resolution
# of the data it was trained on, in its checkpoint). The graph draws context frames at the largest
# size its two models work at (``registry.context_resolution``).
FOLLOWS_INPUT, AT_DATA_RESOLUTION = None, "data"

# What an object model says to a batch without the object states it rolls out from
NO_STATES = "an object model rolls out from the context's object states, and the request " \
    "carries none"

# What a classifier scores: "frames" (context + predicted), "latents" (the forward model's, when it
# gives them; the frames otherwise) or "first_frame" (the first context frame and the action).
READS = ("frames", "latents", "first_frame")


class Classifier(Protocol):
    name: str
    version: str
    reads: str  # one of READS

    def score(self, frames: np.ndarray, latents: np.ndarray | None = None,
              actions: np.ndarray | None = None) -> np.ndarray:
        """frames: K×T×H×W uint8 colour codes (context + rollout), optional K×… latents and K×3
        actions → K float scores (higher = more likely solved)."""

    def score_prefixes(self, frames: np.ndarray, latents: np.ndarray | None,
                       actions: np.ndarray | None, lengths) -> np.ndarray:
        """P×K scores: every rollout scored on its first n frames, for each n of ``lengths`` (a τ′
        sweep from one rollout). A classifier that does not read frames may get only the context
        frames; ``lengths`` still count the rollout's frames, and the longest is the whole rollout."""


def score_each_prefix(score, frames: np.ndarray, latents: np.ndarray | None,
                      actions: np.ndarray | None, lengths) -> np.ndarray:
    """``Classifier.score_prefixes`` for a classifier that shares no work between prefixes: one
    ``score`` call per prefix. Latents end with one entry per frame, so they lose as many entries
    from the end as the frames do."""
    total = max(frames.shape[1], *lengths)
    return np.stack([score(frames[:, :n], trim_latents(latents, total - n), actions)
                     for n in lengths])


def needs_predicted_frames(reads: str, gives_latents: bool) -> bool:
    """Whether a classifier that ``reads`` this scores a forward model's predicted frames."""
    return reads == "frames" or (reads == "latents" and not gives_latents)


def trim_latents(latents: np.ndarray | None, surplus: int) -> np.ndarray | None:
    """The latents of a rollout ``surplus`` frames shorter."""
    if latents is None or surplus == 0:
        return latents
    return latents[:, :latents.shape[1] - surplus]


def check_frameless_request(classifier, frames: int, latents, lengths) -> None:
    """A request whose prefixes are longer than its frames carries the context only, for a
    classifier that scores latents; any other would score frames it was never sent."""
    if max(lengths) <= frames:
        return
    reads = getattr(classifier, "reads", "frames")  # a backend from elsewhere may not say
    if needs_predicted_frames(reads, gives_latents=latents is not None):
        raise ValueError(f"{classifier.name} scores predicted frames, and the request carries "
                         f"only {frames} frames per rollout for prefixes up to {max(lengths)}")


def check_frames(frames: np.ndarray, frame_size) -> None:
    """ValueError unless ``frames`` (…×H×W) are frames of this benchmark that a model working at
    ``frame_size`` px (``FOLLOWS_INPUT``: any) reads: square, a side that divides the scene's
    SCENE_SIZE and is a multiple of the model's size, and colour codes 0..NUM_COLORS-1."""
    h, w = frames.shape[-2:]
    if h != w or not h or SCENE_SIZE % h:
        raise ValueError(f"frames of {h}×{w} px are not frames of the {SCENE_SIZE}-px scene "
                         f"(square, of a side that divides {SCENE_SIZE})")
    if frame_size is not FOLLOWS_INPUT and h % frame_size:
        raise ValueError(f"this model reads {frame_size}-px frames (or a multiple), not {h}-px "
                         f"ones")
    if frames.size and int(frames.max()) >= NUM_COLORS:
        raise ValueError(f"frames hold colour code {int(frames.max())}; the codes are "
                         f"0..{NUM_COLORS - 1}")
