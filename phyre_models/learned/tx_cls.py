"""Tx-Cls: the object-based classifier of the seed paper (§3.3 "Object-based classifier", appendix
"Hyperparameters" and "Tx-Cls vs Conv3D-Pixel"; reference notes §1.5, last item): a Transformer
over the object states of a rollout.

* Each object state (``phyre_models.learned.object_states.model_inputs``) is embedded by a 2-layer MLP
  (ReLU) to ``dim``; a sinusoidal encoding of its time step (0 … τ+τ′−1) is added.
* A TransformerEncoder with a final LayerNorm runs over the object×time tokens of the whole clip
  (history + rollout), padding rows masked (``ObjectTimeTokens``: static objects give one token).
* The mean of the real tokens goes through a 3-layer MLP (ReLU) to one logit; binary cross-entropy
  on solved / not solved.
* Sizes: phyre-fwd's default (6 layers, 8 heads, 128 dims, mean aggregation) is the paper preset;
  the paper's appendix describes a larger variant (8 layers, 16 heads) trained with SGD at lr
  0.002, momentum 0.9, batch 128, 150k iterations, whose optimiser settings the preset uses.
* Trained on the simulator's true object states (history + future), with a fixed τ′ or, for
  ``tau_prime: -1``, a τ′ drawn per batch from the paper's sweep (``conv3d.rollout_length``).
* In the graph it scores the *latents* of an object forward model (``in``, ``tx``), which carry the
  K×(3+τ′)×N×14 history and rolled-out states; frames alone cannot be scored.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from phyre_bench.constants import FEATURE_SIZE
from phyre_learning.devices import model_input, to_numpy

from ..registry import add_learner
from .conv3d import rollout_length
from .learner import Learner
from .object_states import (
    MODEL_FEATURES,
    ObjectTimeTokens,
    in_token_groups,
    mlp,
    model_inputs,
    sinusoidal_encoding,
    state_history_and_future,
    trim_objects,
)
from .transformer import object_encoder

MAX_TIME_STEPS = 64  # longest clip the time encoding covers (the data has 13 seconds)


class TxClassifierNet(nn.Module):
    """B×T×N×14 states → B logits."""

    def __init__(self, dim=128, heads=8, layers=6, feedforward=512, head_hidden=128, dropout=0.0):
        super().__init__()
        self.embed = mlp([MODEL_FEATURES, dim, dim])
        self.register_buffer("time_code", sinusoidal_encoding(MAX_TIME_STEPS, dim),
                             persistent=False)
        self.encoder = object_encoder(dim, heads, layers, feedforward, dropout, final_norm=True)
        self.head = mlp([dim, head_hidden, head_hidden, 1])

    def forward(self, states):
        if states.shape[1] > MAX_TIME_STEPS:
            raise ValueError(f"clips of at most {MAX_TIME_STEPS} states, got {states.shape[1]}")
        return in_token_groups(self._logits, states)

    def _logits(self, states):
        tokens = ObjectTimeTokens(states)
        x = self.embed(model_inputs(tokens.rows)) + self.time_code[tokens.times]  # B×L×dim
        y = self.encoder(x, src_key_padding_mask=tokens.padding)
        real = (~tokens.padding).float()[..., None]
        pooled = (y * real).sum(1) / real.sum(1).clamp(min=1)  # mean over real tokens
        return self.head(pooled).squeeze(1)


def check_state_latents(latents, count: int) -> np.ndarray:
    """The forward model's latents as K×T×N×14 object states, or a ValueError saying why not."""
    if latents is None:
        raise ValueError("tx_cls scores object states: run it on an object forward model (in, tx), "
                         "whose latents carry the rolled-out states; frames alone are not enough")
    states = np.asarray(latents, np.float32)
    if states.ndim != 4 or states.shape[-1] != FEATURE_SIZE or len(states) != count:
        raise ValueError(f"tx_cls needs K×T×N×{FEATURE_SIZE} object-state latents for K={count} "
                         f"rollouts (from the in / tx forward models), got shape {states.shape}")
    if not np.isin(states[..., 4:], (0.0, 1.0)).all():
        raise ValueError("tx_cls latents are not object states: shape and colour features must be "
                         "one-hot")
    return states


class TxClsLearner(Learner):
    name, kind = "tx_cls", "classifier"
    reads = "latents"
    PRESETS = {
        "cpu": {"train": {"steps": 3000, "batch": 64, "lr": 1e-3},
                "model": {"context": "3f", "tau_prime": 10, "dim": 64, "heads": 4, "layers": 2,
                          "feedforward": 128, "head_hidden": 64, "dropout": 0.0}},
        "paper": {"train": {"steps": 150_000, "batch": 128, "optimizer": "sgd", "lr": 0.002,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"context": "3f", "tau_prime": 10, "dim": 128, "heads": 8, "layers": 6,
                            "feedforward": 2048, "head_hidden": 128, "dropout": 0.1}},
    }

    def build(self, args):
        return TxClassifierNet(args["dim"], args["heads"], args["layers"], args["feedforward"],
                               args["head_hidden"], args["dropout"])

    @property
    def version(self) -> str:
        return f"{self.context}-objects"

    def _clip(self, batch: dict, tau_prime: int) -> torch.Tensor:
        states = trim_objects(batch["states"], batch["num_objects"])
        history, future = state_history_and_future(states, self.context, tau_prime)
        return torch.cat([history, future], 1)  # B×(3+τ′)×N×14

    def loss(self, batch):
        tau_prime = rollout_length(self.args["tau_prime"])
        logits = self.net(self._clip(batch, tau_prime))
        loss = F.binary_cross_entropy_with_logits(logits, batch["labels"])
        return loss, {"ce": loss.item(), "tau_prime": tau_prime}

    def val_scores(self, batch):
        tau_prime = 10 if self.args["tau_prime"] < 0 else self.args["tau_prime"]
        return torch.sigmoid(self.net(self._clip(batch, tau_prime)))

    @torch.no_grad()
    def score(self, frames: np.ndarray, latents=None, actions=None) -> np.ndarray:
        """K rollouts → K scores, from the object states in ``latents`` (the frames are unused)."""
        states = check_state_latents(latents, len(frames))
        return to_numpy(torch.sigmoid(self.net(model_input(self.net, states))))


add_learner(TxClsLearner, "Tx-Cls: a Transformer over rolled-out object states (§3.3)")
