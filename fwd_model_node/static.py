"""The no-motion forward model: it repeats the last context frame (the FPA floor)."""
from __future__ import annotations

import numpy as np

from .base import RolloutBatch, RolloutResult, register


class StaticModel:
    name, version = "static", "last-frame"

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        last = batch.context[:, -1:]
        return RolloutResult(np.repeat(last, batch.tau_prime, axis=1))


@register("static")
def _make(checkpoint):
    if checkpoint:
        raise ValueError("the static model takes no checkpoint")
    return StaticModel()
