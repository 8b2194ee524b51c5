"""Learned classifiers as graph backends: ``NAME:CHECKPOINT`` loads a checkpoint written by
``phyre-ros train``. ``conv3d_latent`` is the classifier half of a Dec[Joint] checkpoint."""
from __future__ import annotations

from .base import register

# classifier name → the trained model whose checkpoint it reads
CHECKPOINT_MODEL = {"conv3d_latent": "dec_joint", "conv3d_pixel": "conv3d_pixel", "dqn": "dqn",
                    "tx_cls": "tx_cls"}


class LearnedClassifier:
    def __init__(self, name: str, checkpoint: str | None):
        from fwd_model_node.training import load_learner
        if not checkpoint:
            raise ValueError(f"{name} needs a checkpoint: {name}:PATH (a file or run directory "
                             f"written by `phyre-ros train`)")
        self.learner = load_learner(checkpoint)
        if self.learner.name != CHECKPOINT_MODEL[name]:
            raise ValueError(f"{checkpoint} holds a {self.learner.name} model; {name} reads "
                             f"{CHECKPOINT_MODEL[name]} checkpoints")
        self.name = name
        self.version = f"{self.learner.version}-step{self.learner.checkpoint['step']}"

    def score(self, frames, latents=None, actions=None):
        return self.learner.score(frames, latents, actions)


for _name in CHECKPOINT_MODEL:
    register(_name)(lambda checkpoint, name=_name: LearnedClassifier(name, checkpoint))
