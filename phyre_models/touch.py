"""A hand-written pixel classifier: does green touch blue/purple for long enough?

Green "touches" a goal colour in a frame when a goal pixel lies within ``REACH`` pixels of a green
pixel (rasterised objects in contact are 0–1 px apart). At 1 fps, the 3-second rule means contact in 3
consecutive frames (180 steps always contain 3 frame times). The score is the longest run of touching
frames, capped at 3 and scaled to [0, 1], plus a small tie-breaker for the share of touching frames.
"""
from __future__ import annotations

import numpy as np

from phyre_bench import native
from phyre_bench.constants import BLUE, GREEN, PURPLE, SCENE_SIZE

from .interfaces import score_each_prefix
from .registry import add_backend

REACH = 1
FRAMES_NEEDED = 3


def _dilate(mask: np.ndarray, reach: int) -> np.ndarray:
    out = mask.copy()
    for _ in range(reach):
        grown = out.copy()
        grown[..., 1:, :] |= out[..., :-1, :]
        grown[..., :-1, :] |= out[..., 1:, :]
        grown[..., :, 1:] |= out[..., :, :-1]
        grown[..., :, :-1] |= out[..., :, 1:]
        out = grown
    return out


def touching(frames: np.ndarray) -> np.ndarray:
    """K×T×H×W frames → K×T booleans: green within REACH px of blue or purple (the pixels that
    REACH 4-neighbour dilations of green cover). Compiled (``phyre_bench/native.c``, the same
    test on the rows between a frame's first and last green pixel) where it could be built."""
    frames = np.ascontiguousarray(frames, dtype=np.uint8)
    if native.lib is None:
        return _touching_with_numpy(frames)
    flags = np.zeros(frames.shape[:-2], np.uint8)
    height, width = frames.shape[-2:]
    native.lib.touching_frames(native.ffi.from_buffer("uint8_t[]", frames), flags.size, height,
                               width, GREEN, BLUE, PURPLE, REACH,
                               native.ffi.from_buffer("uint8_t[]", flags))
    return flags.astype(bool)


def _touching_with_numpy(frames: np.ndarray) -> np.ndarray:
    """``touching`` in numpy. Only the window around a frame's green pixels (their bounding box,
    REACH px wider) can hold a touching pixel, so each frame is judged there: the same answer as
    on the whole frame at a small part of the cost (the ball and the green objects are small)."""
    flat = frames.reshape(-1, *frames.shape[-2:])
    width = flat.shape[-1]
    green_byte = bytes([GREEN])
    out = np.zeros(len(flat), bool)
    for n in range(len(flat)):
        # The first and last green pixel (memchr over the frame's bytes, not a numpy pass over the
        # whole frame) bound the rows that hold green; the columns come from those rows alone.
        # One frame's bytes at a time: a copy of the whole batch (40 MB for 50 oracle rollouts)
        # is fresh memory, whose page faults cost this machine more than the search itself.
        raw = flat[n].tobytes()
        first = raw.find(green_byte)
        if first < 0:
            continue
        last = raw.rfind(green_byte)
        top_row, bottom_row = first // width, last // width
        cols = np.flatnonzero((flat[n, top_row:bottom_row + 1] == GREEN).any(axis=0))
        top, left = max(top_row - REACH, 0), max(cols[0] - REACH, 0)
        window = flat[n, top:bottom_row + REACH + 1, left:cols[-1] + REACH + 1]
        near_green = _dilate(window == GREEN, REACH)
        out[n] = (near_green & ((window == BLUE) | (window == PURPLE))).any()
    return out.reshape(frames.shape[:-2])


def longest_run(flags: np.ndarray) -> np.ndarray:
    """K×T booleans → K lengths of the longest run of True."""
    best = np.zeros(len(flags), dtype=int)
    run = np.zeros(len(flags), dtype=int)
    for t in range(flags.shape[1]):
        run = np.where(flags[:, t], run + 1, 0)
        best = np.maximum(best, run)
    return best


class TouchClassifier:
    name, version = "touch", f"reach{REACH}-frames{FRAMES_NEEDED}"
    reads = "frames"
    frame_size = SCENE_SIZE  # REACH is in 256-px pixels

    def score(self, frames, latents=None, actions=None) -> np.ndarray:
        frames = np.asarray(frames)
        if frames.shape[-1] != SCENE_SIZE:
            raise ValueError(f"touch judges {SCENE_SIZE}-px frames, not {frames.shape[-1]}-px ones")
        flags = touching(frames)
        run = np.minimum(longest_run(flags), FRAMES_NEEDED) / FRAMES_NEEDED
        return (0.9 * run + 0.1 * flags.mean(axis=1)).astype(np.float32)

    def score_prefixes(self, frames, latents, actions, lengths) -> np.ndarray:
        return score_each_prefix(self.score, frames, latents, actions, lengths)


add_backend("touch", "classifier", TouchClassifier,
            "hand-written: green within 1 px of blue/purple in 3 consecutive frames")
