"""The simulator as forward model (the paper's "oracle", §4): it re-simulates the action and returns
the true future frames, so its FPA is 100 %. A rollout that ends early (solved) is padded with its
last frame, as phyre-fwd pads clips."""
from __future__ import annotations

import numpy as np

from phyre_sim_node.batch import padded
from phyre_sim_node.constants import DEFAULT_STRIDE
from phyre_sim_node.world import simulate

from .base import RolloutBatch, RolloutResult, register


class OracleModel:
    name, version = "oracle", "simulator"

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        tau = batch.context.shape[1]
        # Only the first τ + τ′ frames are needed: stop each run after the last of them.
        steps = (tau + batch.tau_prime - 1) * DEFAULT_STRIDE + 1
        out = []
        for action in batch.actions:
            result = simulate(batch.task, action, frames=True, max_steps=steps)
            if result.frames is None:
                raise ValueError(f"action {action.tolist()} is invalid: {result.reason}")
            out.append(padded(result.frames, tau + batch.tau_prime)[tau:])
        return RolloutResult(np.stack(out))


@register("oracle")
def _make(checkpoint):
    if checkpoint:
        raise ValueError("the oracle takes no checkpoint")
    return OracleModel()
