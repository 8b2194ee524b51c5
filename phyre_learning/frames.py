"""Frames between the simulator's 256×256 colour codes and a model's resolution and tensors.

Models see a frame as 7 one-hot channels (phyre-fwd's preprocessing). Down-sampling is nearest
neighbour (the centre pixel of each block, ``render.downsample``), so colour codes stay colour codes;
predictions go back to the context's size by repeating each pixel (``render.upsample``).

Clips: the pixel models always read a 3-frame history (seed paper §4.2). 3f models see seconds 0–2
and predict from second 3; 1f models see [blank, blank, second 0] (phyre-fwd's two prepended empty
frames) and predict from second 1.
"""
from __future__ import annotations

import torch

from phyre_bench.constants import NUM_COLORS

HISTORY = 3  # frames every pixel model reads


def one_hot(frames):
    """uint8 tensor (…, H, W) → float tensor (…, 7, H, W), its colour axis innermost in memory:
    the layout that picks the convolution kernels after it (another would change their rounding).
    Compares with the seven codes instead of ``torch.nn.functional.one_hot``, which goes through
    int64 (8 × the float output's memory): the same tensor in two thirds of the time."""
    if frames.numel() and int(frames.max()) >= NUM_COLORS:
        raise ValueError(f"frames hold colour code {int(frames.max())}; the codes are "
                         f"0..{NUM_COLORS - 1}")
    codes = torch.arange(NUM_COLORS, dtype=frames.dtype, device=frames.device)
    return (frames.unsqueeze(-1) == codes).float().movedim(-1, -3)  # …×H×W×7 in memory


def first_max(logits: torch.Tensor, dim: int) -> torch.Tensor:
    """``logits.argmax(dim)`` as uint8 colour codes. Ties go to the first index either way, but
    torch's argmax over an inner dimension of a contiguous tensor is several times slower than
    over the last one, so the colour axis is moved there first."""
    return logits.movedim(dim, -1).contiguous().argmax(-1).to(torch.uint8)


def history_and_future(frames: torch.Tensor, context: str, tau_prime: int):
    """B×T×H×W uint8 clips → (B×3×H×W history, B×τ′×H×W future) for '1f' or '3f' models."""
    if context == "3f":
        return frames[:, :HISTORY], frames[:, HISTORY:HISTORY + tau_prime]
    if context == "1f":
        blank = torch.zeros_like(frames[:, :HISTORY - 1])
        return torch.cat([blank, frames[:, :1]], 1), frames[:, 1:1 + tau_prime]
    raise ValueError(f"context must be '1f' or '3f', got {context!r}")


def history_from_context(context: torch.Tensor, mode: str) -> torch.Tensor:
    """The τ simulator frames a node receives (B×τ×H×W) → the 3-frame history the model reads."""
    if mode == "1f":
        blank = torch.zeros_like(context[:, :1]).expand(-1, HISTORY - 1, -1, -1)
        return torch.cat([blank, context[:, :1]], 1)
    if context.shape[1] < HISTORY:
        raise ValueError(f"a 3f model needs {HISTORY} context frames, got {context.shape[1]}")
    return context[:, :HISTORY]
