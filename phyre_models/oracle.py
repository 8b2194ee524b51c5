"""The simulator as forward model (the paper's "oracle", §4): it re-simulates the action and returns
the true future frames, so its FPA is 100 %. A rollout that ends early (solved) is padded with its
last frame, as phyre-fwd pads clips."""
from __future__ import annotations

import numpy as np

from phyre_bench.constants import DEFAULT_STRIDE

from .interfaces import FOLLOWS_INPUT, RolloutBatch, RolloutResult
from .registry import add_backend


class OracleModel:
    name, version = "oracle", "simulator"
    gives_latents = False
    # Any: it draws its predictions straight at the context's size, which holds exactly the pixels
    # a model of that size keeps of the 256-px truth (phyre_bench.render). The graph then draws
    # at the size its classifier reads (64 px for Conv3D-Pixel), and at 256 px for ``touch``.
    frame_size = FOLLOWS_INPUT
    reads_task = True  # it simulates the task's scene: the one model whose server needs the tasks

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        # Imported here, not with the module: the registry imports every backend module, and a
        # forward-model node serving a learned model needs no simulator.
        from phyre_bench.world import simulate_batch

        if batch.task is None:
            raise ValueError("the oracle simulates the task, and the batch names none")
        tau = batch.context.shape[1]
        # Only the first τ + τ′ frames are needed: stop each run after the last of them.
        steps = (tau + batch.tau_prime - 1) * DEFAULT_STRIDE + 1
        wanted = batch.wanted(batch.actions)
        out = np.empty((len(wanted), batch.tau_prime) + batch.context.shape[2:], np.uint8)
        # The context frames are given: they are not drawn again. A run solved within them
        # keeps its last frame, which pads the whole rollout. Each rollout is drawn straight
        # into its row of the batch's array.
        results = simulate_batch(batch.task, wanted, out, max_steps=steps, skip_frames=tau,
                                 resolution=batch.context.shape[-1])
        for action, result in zip(wanted, results):
            if result.frames is None:
                raise ValueError(f"action {action.tolist()} is invalid: {result.reason}")
        return RolloutResult(out)


add_backend("oracle", "forward", OracleModel, "the simulator itself (the paper's oracle)")
