"""The no-motion forward model: it repeats the last context frame (the FPA floor)."""
from __future__ import annotations

import numpy as np

from .interfaces import FOLLOWS_INPUT, RolloutBatch, RolloutResult
from .registry import add_backend


class StaticModel:
    name, version = "static", "last-frame"
    gives_latents = False
    frame_size = FOLLOWS_INPUT

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        last = batch.wanted(batch.context)[:, -1:]
        return RolloutResult(np.repeat(last, batch.tau_prime, axis=1))


add_backend("static", "forward", StaticModel, "repeats the last context frame (the FPA floor)")
