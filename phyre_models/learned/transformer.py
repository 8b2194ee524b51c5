"""Tx: the Transformer forward model of the seed paper (§3.2 "Object-based models", appendix
"Hyperparameters"; reference notes §1.5), on object states with a 3-state history.

* Each object state (``object_states.model_inputs``) is embedded by a 2-layer MLP (ReLU) to
  ``dim`` = 128; a sinusoidal encoding of its time step in the history (0, 1, 2) is added.
* A TransformerEncoder (paper: 6 layers, 8 heads) attends over the object×time tokens, padding rows
  masked (``object_states.ObjectTimeTokens``: static objects give one token, at the last step).
* The outputs at the last time step go through a 3-layer MLP head (100 hidden, ReLU) that predicts
  the residual Δ(x, y, θ) added to the last state (``apply_delta``: static objects kept, x, y
  clipped to [0, 1], θ wrapped into [0, 1)).
* Training (``object_states.ObjectForwardLearner``): teacher forcing on 4-state windows, the state
  L2 loss, the noise schedule; Adam, lr 1e-4, batch 64 (paper: 200k iterations). The paper states
  neither dropout nor feed-forward width; the paper preset keeps PyTorch's defaults (0.1, 2048;
  unverified), the CPU one has no dropout and a 3e-4 learning rate (untuned, for short runs).
* Batches are run in groups of clips with similar token counts (``in_token_groups``): the same
  result, at a fraction of the attention cost.
"""
from __future__ import annotations

import torch
from torch import nn

from phyre_learning.frames import HISTORY

from ..registry import add_learner
from .object_states import (
    MODEL_FEATURES,
    ObjectForwardLearner,
    ObjectTimeTokens,
    apply_delta,
    in_token_groups,
    mlp,
    model_inputs,
    object_masks,
    sinusoidal_encoding,
)

POSE = 3  # x, y, θ


def object_encoder(dim: int, heads: int, layers: int, feedforward: int, dropout: float,
                   final_norm: bool = False) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(dim, heads, feedforward, dropout, batch_first=True)
    return nn.TransformerEncoder(layer, layers, norm=nn.LayerNorm(dim) if final_norm else None,
                                 enable_nested_tensor=False)


class ObjectTransformer(nn.Module):
    """B×3×N×14 history → B×N×14 next states."""

    def __init__(self, dim=128, heads=8, layers=6, feedforward=512, head_hidden=100, dropout=0.0):
        super().__init__()
        self.embed = mlp([MODEL_FEATURES, dim, dim])
        self.register_buffer("time_code", sinusoidal_encoding(HISTORY, dim), persistent=False)
        self.encoder = object_encoder(dim, heads, layers, feedforward, dropout)
        self.head = mlp([dim, head_hidden, head_hidden, POSE])

    def forward(self, history):
        return in_token_groups(self._next_states, history)

    def _next_states(self, history):
        last = history[:, -1]
        _, dynamic = object_masks(last)
        tokens = ObjectTimeTokens(history)
        x = self.embed(model_inputs(tokens.rows)) + self.time_code[tokens.times]  # B×L×dim
        y = self.encoder(x, src_key_padding_mask=tokens.padding)
        positions = tokens.last_step_positions()[..., None].expand(-1, -1, y.shape[-1])
        at_last = torch.gather(y, 1, positions)  # B×N×dim, each object's token at the last step
        return apply_delta(last, self.head(at_last), dynamic)  # static / padding rows ignored


class TxLearner(ObjectForwardLearner):
    name = "tx"
    PRESETS = {
        "cpu": {"train": {"steps": 3000, "batch": 64, "lr": 3e-4},
                "model": {"context": "3f", "tau_prime": 10, "dim": 64, "heads": 4, "layers": 2,
                          "feedforward": 128, "head_hidden": 100, "dropout": 0.0}},
        "paper": {"train": {"steps": 200_000, "batch": 64, "lr": 1e-4,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"context": "3f", "tau_prime": 10, "dim": 128, "heads": 8, "layers": 6,
                            "feedforward": 2048, "head_hidden": 100, "dropout": 0.1}},
    }

    def build(self, args):
        return ObjectTransformer(args["dim"], args["heads"], args["layers"], args["feedforward"],
                                 args["head_hidden"], args["dropout"])


add_learner(TxLearner, "Tx: a Transformer on object states (§3.2)")
