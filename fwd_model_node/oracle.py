"""The simulator as forward model (the paper's "oracle", §4): it re-simulates the action and returns
the true future frames, so its FPA is 100 %. A rollout that ends early (solved) is padded with its
last frame, as phyre-fwd pads clips."""
from __future__ import annotations

import numpy as np

from phyre_sim_node.world import simulate

from .base import RolloutBatch, RolloutResult, register


def future_frames(frames: np.ndarray, start: int, count: int) -> np.ndarray:
    """frames[start:start+count], padded with the last frame."""
    if count == 0:
        return np.zeros((0,) + frames.shape[1:], np.uint8)
    index = np.minimum(np.arange(start, start + count), len(frames) - 1)
    return frames[index]


class OracleModel:
    name, version = "oracle", "simulator"

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        tau = batch.context.shape[1]
        out = []
        for action in batch.actions:
            result = simulate(batch.task, action, frames=True)
            if result.frames is None:
                raise ValueError(f"action {action.tolist()} is invalid: {result.reason}")
            out.append(future_frames(result.frames, tau, batch.tau_prime))
        return RolloutResult(np.stack(out))


@register("oracle")
def _make(checkpoint):
    if checkpoint:
        raise ValueError("the oracle takes no checkpoint")
    return OracleModel()
