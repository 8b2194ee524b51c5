"""What every learned model provides: the train loop (``phyre_learning/training.py``), validation and
the node backends call these methods, and nothing else.

A learner owns its torch modules. Its class carries the model's ``name``, its ``kind`` ("forward":
serves rollouts, "classifier": serves scores, "joint": both) and its ``PRESETS`` (preset name →
``{"train": TrainConfig overrides, "model": model arguments}``); its model file registers it with
``registry.add_learner``. A subclass builds its network (``build``) and writes the methods of its
kind; every method it does not need keeps the default below.
"""
from __future__ import annotations

import numpy as np
import torch

from phyre_learning.dataset import DataConfig, TrainingData
from phyre_learning.training import batch_tensors

from ..interfaces import AT_DATA_RESOLUTION, RolloutBatch, RolloutResult, score_each_prefix


class Learner:
    name: str
    kind: str  # forward | classifier | joint
    PRESETS: dict
    reads = "frames"  # classifiers: what they score (interfaces.READS)
    gives_latents = False  # forward models: whether rollouts come with latents a classifier reads
    reads_states = False  # forward models: whether rollouts need the context's object states
    # Frames are read at the data's resolution, and predicted frames made at it and repeated up to
    # the context's size (interfaces.AT_DATA_RESOLUTION); object models draw their own at 256 px.
    frame_size: int | str = AT_DATA_RESOLUTION

    def __init__(self, model_args: dict, data: DataConfig):
        self.args = dict(self.PRESETS["cpu"]["model"], **model_args)  # the cpu preset fills gaps
        self.data = data
        self.context = self.args.get("context")  # "1f" or "3f", for models that read frames
        self.net = self.build(self.args)

    def build(self, args: dict) -> torch.nn.Module:
        raise NotImplementedError(f"{type(self).__name__} must build its network")

    @property
    def version(self) -> str:
        """What the node reports (with the checkpoint's step): context mode and data resolution."""
        resolution = f"r{self.data.resolution}"
        return f"{self.context}-{resolution}" if self.context else resolution

    def modules(self) -> torch.nn.Module:
        """Everything that trains and is saved in the checkpoint."""
        return self.net

    # --- training --------------------------------------------------------------------------------
    def train_batch(self, data: TrainingData, rng: np.random.Generator, size: int,
                    items: np.ndarray) -> dict:
        """A training batch of ``size`` of the shared set's ``items`` (``batch_tensors``); the DQN
        draws its own from the whole action cache."""
        return batch_tensors(data, rng.choice(items, size, replace=False))

    def loss(self, batch: dict) -> tuple[torch.Tensor, dict]:
        """A training batch → (loss, named parts for the log)."""
        raise NotImplementedError

    # --- classifiers and joint models ------------------------------------------------------------
    def val_scores(self, batch: dict) -> torch.Tensor:
        """Validation items → scores, from what the agent sees (context frames, actions)."""
        raise NotImplementedError(f"{self.name} is a {self.kind} model: it gives no scores")

    def score(self, frames: np.ndarray, latents=None, actions=None) -> np.ndarray:
        """K×T×256×256 frames (context + rollout), optional latents and actions → K scores."""
        raise NotImplementedError(f"{self.name} is a {self.kind} model: it gives no scores")

    def score_prefixes(self, frames: np.ndarray, latents, actions, lengths) -> np.ndarray:
        """P×K scores on the first n frames for each n of ``lengths``; a model that can share work
        between prefixes (Conv3D-Pixel) does so."""
        return score_each_prefix(self.score, frames, latents, actions, lengths)

    # --- forward and joint models ----------------------------------------------------------------
    def val_rollout(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Validation items → (predicted, true) future frames at the model's resolution."""
        raise NotImplementedError(f"{self.name} is a {self.kind} model: it predicts nothing")

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        """K×τ context frames (or, for object models, the task and actions) → K×τ′×256×256
        predicted frames and the latents a classifier may score."""
        raise NotImplementedError(f"{self.name} is a {self.kind} model: it predicts nothing")
