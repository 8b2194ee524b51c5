"""Autoregressive rollouts, as the paper's forward models make them at test time (§3.2): a step maps
a window of the last 3 states (feature maps for Dec, object states for IN and Tx) to the next one;
the window then drops its oldest state and takes the prediction."""
from __future__ import annotations

from typing import Callable

import torch


def roll(step: Callable[[torch.Tensor], torch.Tensor], history: torch.Tensor,
         steps: int) -> torch.Tensor:
    """B×3×… history → B×steps×… predicted states."""
    window, out = history, []
    for _ in range(steps):
        nxt = step(window)
        out.append(nxt)
        window = torch.cat([window[:, 1:], nxt[:, None]], 1)
    if not out:
        return history[:, :0]
    return torch.stack(out, 1)
