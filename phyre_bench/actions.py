"""Tier-B actions (spec §3.1): mapping (x, y, r) ∈ [0,1]³ to a red ball, validity, quantisation.

Everything is vectorised over a batch of actions, because the action cache checks thousands of actions
against the same scene.
"""
from __future__ import annotations

import math

import numpy as np

from .constants import MAX_RADIUS, MIN_RADIUS, SCENE_SIZE

OCCLUSION_TOLERANCE = 1e-5


def to_pixels(actions) -> np.ndarray:
    """N×3 actions → N×3 continuous (x_px, y_px, r_px)."""
    a = np.asarray(actions, dtype=np.float64).reshape(-1, 3)
    return np.stack([a[:, 0] * (SCENE_SIZE - 1), a[:, 1] * (SCENE_SIZE - 1),
                     MIN_RADIUS + a[:, 2] * (MAX_RADIUS - MIN_RADIUS)], axis=1)


def action_space(n: int, seed: int) -> np.ndarray:
    """PHYRE's discrete action space (``build_discrete_action_space``): uniform draws from [0, 1]³,
    kept when the ball fits inside the scene, the first ``n`` of them, float32 n×3. Each draw is
    judged as float32, the precision actions cross the graph in; drawing in blocks consumes the
    random stream exactly as PHYRE's one-at-a-time loop."""
    rng = np.random.RandomState(seed)
    kept, total = [], 0
    while total < n:
        block = rng.random_sample((max(1024, n), 3)).astype(np.float32)
        block = block[mapping_reasons(block) == ""]
        kept.append(block)
        total += len(block)
    return np.concatenate(kept)[:n]


def mapping_reasons(actions) -> np.ndarray:
    """Per action: '' when range and in-scene checks pass, else the reason it is invalid."""
    a = np.asarray(actions, dtype=np.float64).reshape(-1, 3)
    px = to_pixels(a)
    reasons = np.full(len(a), "", dtype=object)
    x, y, r = px[:, 0], px[:, 1], px[:, 2]
    outside = (x < r) | (x > SCENE_SIZE - r) | (y < r) | (y > SCENE_SIZE - r)
    reasons[outside] = "ball does not fit inside the scene"
    bad = ~np.isfinite(a).all(axis=1) | (a < 0).any(axis=1) | (a > 1).any(axis=1)
    reasons[bad] = "action components must be finite and in [0, 1]"
    return reasons


def quantised_ball(action) -> tuple[tuple[float, float, float] | None, str]:
    """Scalar twin of ``mapping_reasons`` then ``quantise`` for one action: ((x, y, r) or None,
    reason). The same float64 operations in the same order, so the same answers; numpy's per-call
    cost dominates a single action."""
    values = np.asarray(action, dtype=np.float64).ravel()
    if values.size != 3:
        raise ValueError(f"an action has 3 components (x, y, r), not {values.size}")
    a0, a1, a2 = values.tolist()
    if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in (a0, a1, a2)):
        return None, "action components must be finite and in [0, 1]"
    x, y = a0 * (SCENE_SIZE - 1), a1 * (SCENE_SIZE - 1)
    r = MIN_RADIUS + a2 * (MAX_RADIUS - MIN_RADIUS)
    if x < r or x > SCENE_SIZE - r or y < r or y > SCENE_SIZE - r:
        return None, "ball does not fit inside the scene"
    return (float(math.trunc(x)), float(math.trunc(y)), float(math.floor(r + 0.5))), ""


def quantise(pixels: np.ndarray) -> np.ndarray:
    """Continuous N×3 pixels → integer centre (truncated) and radius (rounded), as float64."""
    return np.stack([np.trunc(pixels[:, 0]), np.trunc(pixels[:, 1]),
                     np.floor(pixels[:, 2] + 0.5)], axis=1)


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    closest = a + t[:, None] * ab
    return np.linalg.norm(points - closest, axis=1)


def occludes(balls: np.ndarray, parts) -> np.ndarray:
    """Which quantised balls (N×3 x, y, r) overlap any of the given world parts (spec §3.1)."""
    centres, radii = balls[:, :2], balls[:, 2]
    hit = np.zeros(len(balls), dtype=bool)
    for kind, pts, radius in parts:
        if kind == "circle":
            hit |= np.linalg.norm(centres - pts, axis=1) < radii + radius
            continue
        inside = np.ones(len(balls), dtype=bool)
        dist = np.full(len(balls), np.inf)
        for a, b in zip(pts, np.roll(pts, -1, axis=0)):
            edge, rel = b - a, centres - a
            inside &= edge[0] * rel[:, 1] - edge[1] * rel[:, 0] >= 0
            dist = np.minimum(dist, _segment_distance(centres, a, b))
        hit |= inside | (dist < radii - OCCLUSION_TOLERANCE)
    return hit


def neighbourhood(pixels: np.ndarray) -> np.ndarray:
    """The 8 neighbours of one continuous ball (3,), moved by ±0.5 px (PHYRE's stability test)."""
    offsets = [(dx, dy) for dx in (-0.5, 0.0, 0.5) for dy in (-0.5, 0.0, 0.5) if dx or dy]
    return np.array([[pixels[0] + dx, pixels[1] + dy, pixels[2]] for dx, dy in offsets])


def occludes_one(x: float, y: float, r: float, parts) -> bool:
    """Scalar twin of ``occludes`` for one quantised ball; numpy's per-call cost dominates there."""
    for kind, pts, radius in parts:
        if kind == "circle":
            if math.hypot(x - pts[0], y - pts[1]) < r + radius:
                return True
            continue
        inside, nearest = True, math.inf
        n = len(pts)
        for k in range(n):
            ax, ay = pts[k]
            bx, by = pts[(k + 1) % n]
            ex, ey = bx - ax, by - ay
            rx, ry = x - ax, y - ay
            if ex * ry - ey * rx < 0:
                inside = False
            length2 = ex * ex + ey * ey
            t = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 1e-12 else 0.0
            nearest = min(nearest, math.hypot(rx - t * ex, ry - t * ey))
        if inside or nearest < r - OCCLUSION_TOLERANCE:
            return True
    return False
