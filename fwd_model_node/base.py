"""The forward-model interface: a batch of context frames in, predicted future frames out.

Frames are 1 fps colour codes. A batch holds K rollouts of one task: the task, the K actions, and the
first τ frames of each rollout as the simulator rendered them (K×τ×H×W). A model returns K×τ′×H×W
predicted frames (and, for learned models, latents). Backends are built from ``NAME[:CHECKPOINT]`` by
``make_model``, so adding a model is adding a file and a registry line.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from phyre_sim_node.creator import Task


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


MODELS: dict[str, Callable[[str | None], ForwardModel]] = {}


def register(name: str):
    def add(factory):
        MODELS[name] = factory
        return factory
    return add


def make_model(spec: str) -> ForwardModel:
    """'oracle', 'static' or 'NAME:CHECKPOINT'."""
    name, _, checkpoint = spec.partition(":")
    if name not in MODELS:
        raise ValueError(f"unknown forward model {name!r}; known: {', '.join(sorted(MODELS))}")
    return MODELS[name](checkpoint or None)
