"""Rasteriser to colour codes without antialiasing (spec §6.2), and RGB export for people.

Row index = y (row 0 is the floor). Polygons are scan-line filled at pixel-centre height, span ends
rounded half-to-even like C's ``lrint``; circles cover pixels with (x − cx)² + (y − cy)² ≤ r² after
shifting the centre by −0.5 px.
"""
from __future__ import annotations

import numpy as np

from .constants import COLOR_RGB, SCENE_SIZE


class Canvas:
    """A frame of colour codes at ``resolution`` px (a divisor of 256). Below 256 it holds exactly the
    256-px frame's pixel [step // 2 :: step] of every step × step block (what
    ``phyre_learning.frames.downsample`` keeps): the same span rules, evaluated only on those rows
    and columns."""

    def __init__(self, resolution: int = SCENE_SIZE):
        if resolution < 1 or SCENE_SIZE % resolution:
            raise ValueError(f"resolution must divide {SCENE_SIZE}, not {resolution}")
        self.step = SCENE_SIZE // resolution
        self.offset = self.step // 2
        self.columns = self.offset + self.step * np.arange(resolution)  # 256-px columns it samples
        self.image = np.zeros((resolution, resolution), dtype=np.uint8)

    def draw(self, parts, color: int) -> None:
        """Draw world parts (see ``shapes.world_parts``) in ``color``; later draws overwrite."""
        if color == 0:
            return
        for kind, pts, radius in parts:
            if kind == "circle":
                self._circle(pts, radius, color)
            else:
                self._polygon(pts, color)

    def _sampled_rows(self, first: int, last: int) -> np.ndarray:
        """The 256-px rows from ``first`` to ``last`` that this canvas samples."""
        first += (self.offset - first) % self.step
        return np.arange(first, last + 1, self.step)

    def _spans(self, rows: np.ndarray, start: np.ndarray, stop: np.ndarray, color: int) -> None:
        keep = (rows >= 0) & (rows < SCENE_SIZE) & (stop > start)
        if not keep.any():
            return
        rows, start, stop = (rows[keep] - self.offset) // self.step, start[keep], stop[keep]
        mask = (self.columns >= start[:, None]) & (self.columns < stop[:, None])
        block = self.image[rows]
        block[mask] = color
        self.image[rows] = block

    def _polygon(self, pts: np.ndarray, color: int) -> None:
        y0 = max(int(np.ceil(pts[:, 1].min() - 0.5)), 0)
        y1 = min(int(np.floor(pts[:, 1].max() - 0.5)), SCENE_SIZE - 1)
        rows = self._sampled_rows(y0, y1)
        if not len(rows):
            return
        yc = rows + 0.5
        a, b = pts, np.roll(pts, -1, axis=0)
        lo, hi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
        dy = b[:, 1] - a[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (yc[:, None] - a[:, 1]) / dy
        xs = a[:, 0] + t * (b[:, 0] - a[:, 0])
        crosses = (yc[:, None] >= lo) & (yc[:, None] <= hi) & (dy != 0)
        left = np.where(crosses, xs, np.inf).min(axis=1)
        right = np.where(crosses, xs, -np.inf).max(axis=1)
        ok = np.isfinite(left) & np.isfinite(right)
        self._spans(rows[ok], np.rint(left[ok]), np.rint(right[ok]), color)

    def _circle(self, centre: np.ndarray, radius: float, color: int) -> None:
        cx, cy = centre[0] - 0.5, centre[1] - 0.5
        rows = self._sampled_rows(int(np.ceil(cy - radius)), int(np.floor(cy + radius)))
        half = np.sqrt(np.maximum(radius ** 2 - (rows - cy) ** 2, 0.0))
        self._spans(rows, np.ceil(cx - half), np.floor(cx + half) + 1, color)


def to_rgb(frames: np.ndarray) -> np.ndarray:
    """Colour codes (…×H×W) → RGB uint8 (…×H×W×3), rows flipped so row 0 is the top (for people)."""
    return np.flip(np.array(COLOR_RGB, dtype=np.uint8)[np.asarray(frames)], axis=-3)


def save_png(frame: np.ndarray, path, scale: int = 2) -> None:
    from PIL import Image
    rgb = to_rgb(frame).repeat(scale, axis=0).repeat(scale, axis=1)
    Image.fromarray(rgb).save(path)


def save_gif(frames: np.ndarray, path, fps: int = 4, scale: int = 2) -> None:
    from PIL import Image
    rgb = to_rgb(frames).repeat(scale, axis=1).repeat(scale, axis=2)
    images = [Image.fromarray(f) for f in rgb]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
