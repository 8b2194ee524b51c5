"""The simulator as forward model (the paper's "oracle", §4): it re-simulates the action and returns
the true future frames, so its FPA is 100 %. A rollout that ends early (solved) is padded with its
last frame, as phyre-fwd pads clips."""
from __future__ import annotations

import numpy as np

from phyre_bench.batch import make_pool, padded, simulate_many
from phyre_bench.constants import DEFAULT_STRIDE, INVALID
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate

from .interfaces import RolloutBatch, RolloutResult
from .registry import add_backend

# Batches this large go to a pool of all cores, started on first use and kept: simulating and
# rendering every frame makes the oracle the slowest stage of its graph. Small batches (tests,
# single actions) stay in this process rather than start one.
POOL_FROM = 16


class OracleModel:
    name, version = "oracle", "simulator"
    gives_latents = False

    def __init__(self):
        self._pool = None

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        tau = batch.context.shape[1]
        wanted = batch.wanted(batch.actions)
        if len(wanted) >= POOL_FROM and load_tasks().get(batch.task.task_id) is batch.task:
            self._pool = self._pool or make_pool()
            # The same runs as below (frames_only stops after the last frame), on every core.
            statuses, frames, _ = simulate_many(batch.task.task_id, wanted, tau + batch.tau_prime,
                                                pool=self._pool, frames_only=True)
            if (statuses == INVALID).any():
                bad = wanted[int(np.flatnonzero(statuses == INVALID)[0])]
                raise ValueError(f"action {bad.tolist()} is invalid")
            return RolloutResult(frames[:, tau:])
        # Only the first τ + τ′ frames are needed: stop each run after the last of them.
        steps = (tau + batch.tau_prime - 1) * DEFAULT_STRIDE + 1
        out = []
        for action in batch.wanted(batch.actions):
            result = simulate(batch.task, action, frames=True, max_steps=steps)
            if result.frames is None:
                raise ValueError(f"action {action.tolist()} is invalid: {result.reason}")
            out.append(padded(result.frames, tau + batch.tau_prime)[tau:])
        if not out:
            return RolloutResult(np.zeros((0, batch.tau_prime) + batch.context.shape[2:], np.uint8))
        return RolloutResult(np.stack(out))


add_backend("oracle", "forward", OracleModel, "the simulator itself (the paper's oracle)")
