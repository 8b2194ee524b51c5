"""What every model backend is: a forward model (a batch of context frames in, predicted future
frames out) or a classifier (rollouts in, scores out), and the ``NAME[:CHECKPOINT]`` that names one.

Frames are 1 fps colour codes. A batch holds K rollouts of one task: the task, the K actions, and the
first τ frames of each rollout as the simulator rendered them (K×τ×H×W). A forward model returns
K×τ′×H×W predicted frames (and, for learned models, latents). A classifier scores K rollouts
(context + predicted frames, the latents, the actions). No torch here: the nodes that serve only the
simulator or the touch classifier never load it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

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
    task: Task
    actions: np.ndarray  # K×3 in [0,1]
    context: np.ndarray  # K×τ×H×W uint8, the first τ frames at 1 fps
    tau_prime: int  # seconds to predict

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


@dataclass
class RolloutResult:
    frames: np.ndarray  # K×τ′×H×W uint8
    latents: np.ndarray | None = None  # K×… float32, learned models only


class ForwardModel(Protocol):
    name: str
    version: str

    def rollout(self, batch: RolloutBatch) -> RolloutResult: ...


class Classifier(Protocol):
    name: str
    version: str

    def score(self, frames: np.ndarray, latents: np.ndarray | None = None,
              actions: np.ndarray | None = None) -> np.ndarray:
        """frames: K×T×H×W uint8 colour codes (context + rollout), optional K×… latents and K×3
        actions → K float scores (higher = more likely solved)."""

    def score_prefixes(self, frames: np.ndarray, latents: np.ndarray | None,
                       actions: np.ndarray | None, lengths) -> np.ndarray:
        """P×K scores: every rollout scored on its first n frames, for each n of ``lengths`` (a τ′
        sweep from one rollout)."""


def score_each_prefix(score, frames: np.ndarray, latents: np.ndarray | None,
                      actions: np.ndarray | None, lengths) -> np.ndarray:
    """``Classifier.score_prefixes`` for a classifier that shares no work between prefixes: one
    ``score`` call per prefix. Latents end with one entry per frame, so they lose as many entries
    from the end as the frames do."""
    total = frames.shape[1]
    return np.stack([score(frames[:, :n], trim_latents(latents, total - n), actions)
                     for n in lengths])


def trim_latents(latents: np.ndarray | None, surplus: int) -> np.ndarray | None:
    """The latents of a rollout ``surplus`` frames shorter."""
    if latents is None or surplus == 0:
        return latents
    return latents[:, :latents.shape[1] - surplus]
