"""Learned forward models as graph backends: ``NAME:CHECKPOINT`` loads a checkpoint written by
``phyre-ros train`` (``training.py``) and serves its rollouts. torch is imported only when one is built.
"""
from __future__ import annotations

from .base import RolloutBatch, RolloutResult, register

FORWARD_MODELS = ("dec", "dec_joint", "stn", "in", "tx")  # trainable models that predict frames


class LearnedForwardModel:
    def __init__(self, name: str, checkpoint: str | None):
        from .training import load_backend
        self.learner, self.version = load_backend(name, checkpoint, name)
        self.name = name

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        return learner_rollout(self.learner, batch)


def learner_rollout(learner, batch: RolloutBatch) -> RolloutResult:
    if hasattr(learner, "rollout_batch"):
        # Object models (in, tx) start from the true object states of the task and actions
        # (object_states.py), not from the context frames.
        frames, latents = learner.rollout_batch(batch)
    else:
        frames, latents = learner.rollout(batch.context, batch.tau_prime)
    return RolloutResult(frames, latents)


for _name in FORWARD_MODELS:
    register(_name)(lambda checkpoint, name=_name: LearnedForwardModel(name, checkpoint))
