"""The classifier interface: K rollouts (context + predicted frames) in, K scores in [0, 1] out."""
from __future__ import annotations

from typing import Callable, Protocol

import numpy as np


class Classifier(Protocol):
    name: str
    version: str

    def score(self, frames: np.ndarray, latents: np.ndarray | None = None,
              actions: np.ndarray | None = None) -> np.ndarray:
        """frames: K×T×H×W uint8 colour codes (context + rollout), optional K×… latents and K×3
        actions → K float scores (higher = more likely solved)."""


CLASSIFIERS: dict[str, Callable[[str | None], Classifier]] = {}


def register(name: str):
    def add(factory):
        CLASSIFIERS[name] = factory
        return factory
    return add


def make_classifier(spec: str) -> Classifier:
    name, _, checkpoint = spec.partition(":")
    if name not in CLASSIFIERS:
        raise ValueError(f"unknown classifier {name!r}; known: {', '.join(sorted(CLASSIFIERS))}")
    return CLASSIFIERS[name](checkpoint or None)
