"""Learned classifiers as graph backends: ``NAME:CHECKPOINT`` loads a checkpoint written by
``phyre-ros train``. ``conv3d_latent`` is the classifier half of a Dec[Joint] checkpoint."""
from __future__ import annotations

from .base import register, score_prefixes

# classifier name → the trained model whose checkpoint it reads
CHECKPOINT_MODEL = {"conv3d_latent": "dec_joint", "conv3d_pixel": "conv3d_pixel", "dqn": "dqn",
                    "tx_cls": "tx_cls"}


class LearnedClassifier:
    def __init__(self, name: str, checkpoint: str | None):
        from fwd_model_node.training import load_backend
        self.learner, self.version = load_backend(name, checkpoint, CHECKPOINT_MODEL[name])
        self.name = name

    def score(self, frames, latents=None, actions=None):
        return self.learner.score(frames, latents, actions)

    def score_prefixes(self, frames, latents, actions, lengths):
        return score_prefixes(self.learner, frames, latents, actions, lengths)


for _name in CHECKPOINT_MODEL:
    register(_name)(lambda checkpoint, name=_name: LearnedClassifier(name, checkpoint))
