"""The in-process pipeline: simulator, forward model and classifier called as libraries.

It is the reference the ROS graph is measured against (same batches, same code path in
``search.run_search``), and what ``phyre-ros`` uses when no graph is running.
"""
from __future__ import annotations

import numpy as np

from classifier_node import make_classifier
from fwd_model_node import RolloutBatch, make_model
from fwd_model_node.oracle import future_frames
from phyre_sim_node.taskset import load_tasks
from phyre_sim_node.world import simulate


def simulate_batch(task, actions: np.ndarray, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Statuses and K×frames×H×W frames (1 fps, padded with the last frame) for valid actions."""
    statuses, out = [], []
    for action in actions:
        result = simulate(task, action, frames=True)
        if result.frames is None:
            raise ValueError(f"action {np.asarray(action).tolist()} is invalid: {result.reason}")
        statuses.append(result.status)
        out.append(future_frames(result.frames, 0, frames))
    return np.array(statuses, np.int8), np.stack(out)


class InProcessPipeline:
    def __init__(self, fwd: str = "oracle", classifier: str = "touch"):
        self.tasks = load_tasks()
        self.model = make_model(fwd)
        self.classifier = make_classifier(classifier)

    def simulate(self, task_id, actions, frames):
        return simulate_batch(self.tasks[task_id], actions, frames)

    def rollout(self, task_id, actions, context, tau_prime):
        result = self.model.rollout(RolloutBatch(self.tasks[task_id], actions, context, tau_prime))
        return result.frames, result.latents, self.model.name, self.model.version

    def score(self, frames, latents):
        return self.classifier.score(frames, latents)
