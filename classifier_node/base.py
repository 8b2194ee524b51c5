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


def score_prefixes(classifier, frames: np.ndarray, latents: np.ndarray | None,
                   actions: np.ndarray | None, lengths) -> np.ndarray:
    """P×K scores: every rollout scored on its first n frames, for each n of ``lengths`` (a τ′
    sweep from one rollout). Latents end with one entry per frame, so they lose as many entries
    from the end as the frames do. A classifier that can share work between the prefixes (its own
    ``score_prefixes``) does so; any other is called once per prefix."""
    own = getattr(classifier, "score_prefixes", None)
    if own is not None:
        return own(frames, latents, actions, lengths)
    total = frames.shape[1]
    return np.stack([classifier.score(frames[:, :n], trim_latents(latents, total - n), actions)
                     for n in lengths])


def trim_latents(latents: np.ndarray | None, surplus: int) -> np.ndarray | None:
    """The latents of a rollout ``surplus`` frames shorter."""
    if latents is None or surplus == 0:
        return latents
    return latents[:, :latents.shape[1] - surplus]


def make_classifier(spec: str) -> Classifier:
    name, _, checkpoint = spec.partition(":")
    if name not in CLASSIFIERS:
        raise ValueError(f"unknown classifier {name!r}; known: {', '.join(sorted(CLASSIFIERS))}")
    return CLASSIFIERS[name](checkpoint or None)
