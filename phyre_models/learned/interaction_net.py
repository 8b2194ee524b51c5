"""IN: the temporal Interaction Network forward model of the seed paper (§3.2 "Object-based
models", appendix "Hyperparameters"; reference notes §1.5), on object states with a 3-state
history.

* Two Interaction Networks (Battaglia et al. 2016) with different temporal offsets (Watters et al.
  2017): "short" reads the last two history states, "long" the first two.
* Each IN: an object is its current state (``object_states.model_inputs``) and its velocity (the
  change since the previous state). A relation MLP (paper: 5 layers, 100 hidden, 50 out) maps every
  (receiver, sender) pair to an effect; the effects on a receiver are summed over its senders (never
  itself, never padding rows) and an object MLP (paper: 3 layers, 150 hidden) maps [object, summed
  effect] to a velocity of (x, y, θ).
* The two velocities, concatenated with the last state, go through an MLP with 64 hidden units and 2
  ReLU layers that outputs the final Δ(x, y, θ), added to the last state (``apply_delta``: static
  objects kept, x, y clipped to [0, 1], θ wrapped into [0, 1)).
* Only dynamic objects receive effects: static ones never move, so their own prediction is never
  used; they still act on the others as senders.
* Training (``object_states.ObjectForwardLearner``): teacher forcing on 4-state windows, the state
  L2 loss, the noise schedule; Adam, lr 1e-3, batch 64 (paper: 200k iterations).
"""
from __future__ import annotations

import torch
from torch import nn

from ..registry import add_learner
from .object_states import (
    MODEL_FEATURES,
    ObjectForwardLearner,
    apply_delta,
    compact,
    mlp,
    model_inputs,
    object_masks,
    velocities,
)

POSE = 3  # x, y, θ


class InteractionNetwork(nn.Module):
    """One IN on a 2-state window: B×2×N×14 → B×D×3 velocities of the D receivers."""

    def __init__(self, relation_sizes: list[int], object_sizes: list[int]):
        super().__init__()
        self.object_dim = MODEL_FEATURES + POSE
        effect_dim = relation_sizes[-1]
        self.relation = mlp([2 * self.object_dim] + relation_sizes)
        self.object = mlp([self.object_dim + effect_dim] + object_sizes + [POSE])

    def forward(self, window, receivers, senders):
        """receivers: B×D indices of the dynamic objects; senders: B×N bool (real rows)."""
        objects = torch.cat([model_inputs(window[:, 1]), velocities(window[:, 0], window[:, 1])],
                            -1)  # B×N×(15+3)
        n = objects.shape[1]
        receiving = torch.gather(objects, 1, receivers[..., None].expand(-1, -1, self.object_dim))
        pairs = torch.cat([receiving[:, :, None].expand(-1, -1, n, -1),
                           objects[:, None].expand(-1, receivers.shape[1], -1, -1)], -1)  # B×D×N×2o
        effects = self.relation(pairs)  # B×D×N×E
        itself = receivers[:, :, None] == torch.arange(n, device=objects.device)  # B×D×N
        counts = senders[:, None, :] & ~itself
        summed = (effects * counts[..., None]).sum(2)  # B×D×E
        return self.object(torch.cat([receiving, summed], -1))  # B×D×3


class TemporalInteractionNet(nn.Module):
    """B×3×N×14 history → B×N×14 next states."""

    def __init__(self, relation_sizes, object_sizes, combine_hidden: int = 64):
        super().__init__()
        self.short = InteractionNetwork(relation_sizes, object_sizes)  # states 1, 2
        self.long = InteractionNetwork(relation_sizes, object_sizes)  # states 0, 1
        self.combine = mlp([2 * POSE + MODEL_FEATURES, combine_hidden, combine_hidden, POSE])

    def forward(self, history):
        last = history[:, -1]
        valid, dynamic = object_masks(last)
        receivers, real = compact(dynamic)  # B×D: compute only for the objects that move
        v_short = self.short(history[:, 1:3], receivers, valid)
        v_long = self.long(history[:, 0:2], receivers, valid)
        last_inputs = torch.gather(model_inputs(last), 1,
                                   receivers[..., None].expand(-1, -1, MODEL_FEATURES))
        moved = self.combine(torch.cat([v_short, v_long, last_inputs], -1)) * real[..., None]
        delta = last.new_zeros(last.shape[:2] + (POSE,))
        delta = delta.scatter_add(1, receivers[..., None].expand(-1, -1, POSE), moved)  # B×N×3
        return apply_delta(last, delta, dynamic)


class INLearner(ObjectForwardLearner):
    name = "in"
    PRESETS = {
        "cpu": {"train": {"steps": 3000, "batch": 64, "lr": 1e-3},
                "model": {"context": "3f", "tau_prime": 10, "relation_hidden": 64,
                          "relation_layers": 3, "effect_dim": 32, "object_hidden": 64,
                          "object_layers": 2, "combine_hidden": 64}},
        "paper": {"train": {"steps": 200_000, "batch": 64, "lr": 1e-3,
                            "data": {"resolution": 256, "positives": 100, "negatives": 100}},
                  "model": {"context": "3f", "tau_prime": 10, "relation_hidden": 100,
                            "relation_layers": 5, "effect_dim": 50, "object_hidden": 150,
                            "object_layers": 3, "combine_hidden": 64}},
    }

    def build(self, args):
        relation = [args["relation_hidden"]] * (args["relation_layers"] - 1) + [args["effect_dim"]]
        objects = [args["object_hidden"]] * (args["object_layers"] - 1)
        return TemporalInteractionNet(relation, objects, args["combine_hidden"])


add_learner(INLearner, "IN: a temporal Interaction Network on object states (§3.2)")
