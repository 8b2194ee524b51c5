"""Forward-prediction accuracy (seed paper, appendix "FPA metric").

Pixels of non-moving colours (white, purple, black) are zeroed in both frames; FPA of a frame is the
share of pixels that then match. Frames are colour codes, so "all RGB channels close" is code equality.
"""
from __future__ import annotations

import numpy as np

from .constants import BLUE, GRAY, GREEN, RED

MOVING_COLORS = (RED, GREEN, BLUE, GRAY)


def moving_only(frames: np.ndarray) -> np.ndarray:
    frames = np.asarray(frames)
    return np.where(np.isin(frames, MOVING_COLORS), frames, 0)


def fpa(prediction: np.ndarray, ground_truth: np.ndarray) -> np.ndarray:
    """Per-frame FPA in [0, 1] for (…, T, H, W) colour-code frames of equal shape."""
    prediction, ground_truth = np.asarray(prediction), np.asarray(ground_truth)
    if prediction.shape != ground_truth.shape:
        raise ValueError(f"prediction {prediction.shape} and ground truth {ground_truth.shape} differ")
    same = moving_only(prediction) == moving_only(ground_truth)
    return same.mean(axis=(-2, -1))
