"""The in-process pipeline: simulator, forward model and classifier called as libraries.

It is the reference the ROS graph is measured against (same batches, same code path in
``search.run_search``), and what ``phyre-ros`` uses when no graph is running.
"""
from __future__ import annotations

import numpy as np

from phyre_bench.batch import context_states, simulate_many
from phyre_bench.constants import SCENE_SIZE
from phyre_bench.taskset import load_tasks
from phyre_models import ModelSpec, RolloutBatch, make_classifier, make_forward_model
from phyre_models.interfaces import check_frameless_request


class InProcessPipeline:
    """``pool``: a process pool for simulation, as the simulator node uses one."""

    def __init__(self, fwd: ModelSpec | str = "oracle", classifier: ModelSpec | str = "touch",
                 pool=None):
        self.tasks = load_tasks()
        self.model = make_forward_model(fwd)
        self.classifier = make_classifier(classifier)
        self.pool = pool

    @property
    def reads_states(self) -> bool:
        """Whether the forward model rolls out from the context's object states."""
        return bool(getattr(self.model, "reads_states", False))

    def simulate(self, task_id, actions, frames, resolution=SCENE_SIZE, to_end=False,
                 states=False):
        statuses, out, features = simulate_many(task_id, actions, frames, need_features=states,
                                                pool=self.pool, frames_only=not to_end,
                                                resolution=resolution)
        if not states:
            return statuses, out
        return statuses, out, context_states(features, frames,
                                             len(self.tasks[task_id].objects) + 1)

    def rollout(self, task_id, actions, context, tau_prime, frames_for=None, states=None):
        result = self.model.rollout(RolloutBatch(self.tasks[task_id], actions, context, tau_prime,
                                                 frames_for, states))
        return result.frames, result.latents, self.model.name, self.model.version

    def score(self, context, predicted, latents, actions, lengths):
        frames = context if predicted is None else np.concatenate([context, predicted], axis=1)
        check_frameless_request(self.classifier, frames.shape[1], latents, lengths)
        return self.classifier.score_prefixes(frames, latents, actions, lengths)
