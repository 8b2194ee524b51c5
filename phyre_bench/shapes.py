"""Geometry of PHYRE's shapes (spec §2), in pixels, in the body's local frame.

A shape is a list of convex parts. A part is either ``Circle(radius, centre)`` or ``Polygon(vertices)``
with counter-clockwise vertices. The body origin is the shape's reference point (a ball's and a bar's
centre, a jar's base centre); the featurised position of a body is its centre of mass.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .constants import SCENE_SIZE

BAR_THICKNESS = SCENE_SIZE / 50.0  # 5.12 px
STICKS_TILT_DEG = 77.5


@dataclass(frozen=True)
class Circle:
    radius: float
    centre: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Polygon:
    vertices: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class ShapeGeometry:
    parts: tuple[Circle | Polygon, ...]
    diameter: float  # the featurised "diameter" (spec §6.1)

    @functools.cached_property
    def local_points(self) -> tuple[np.ndarray, ...]:
        """Each part's points as an array (a circle's centre as 1×2): built once, not per frame."""
        return tuple(np.array([p.centre] if isinstance(p, Circle) else p.vertices, dtype=np.float64)
                     for p in self.parts)


def _rect(width: float, height: float, cx: float = 0.0, cy: float = 0.0):
    w, h = width / 2.0, height / 2.0
    return Polygon(((cx - w, cy - h), (cx + w, cy - h), (cx + w, cy + h), (cx - w, cy + h)))


def ball(scale: float) -> ShapeGeometry:
    # PHYRE adds 0.5 px to the integer radius for cleaner rasterisation.
    radius = int(scale * SCENE_SIZE / 2) + 0.5
    return ShapeGeometry((Circle(radius),), 2 * radius)


def bar(scale: float) -> ShapeGeometry:
    width = scale * SCENE_SIZE
    return ShapeGeometry((_rect(width, BAR_THICKNESS),), math.hypot(width, BAR_THICKNESS))


def jar_dimensions(scale: float) -> tuple[float, float, float, float]:
    """(height, top width, base width, wall thickness) of a jar."""
    height = scale * SCENE_SIZE
    width = height / 1.2
    base = 0.8 * width
    # Wall thickness follows a log law: one bar thickness at scale 0.3.
    thickness = math.log(height) / math.log(0.3 * SCENE_SIZE) * BAR_THICKNESS
    return height, width, base, thickness


def jar(scale: float) -> ShapeGeometry:
    h, w, b, t = jar_dimensions(scale)
    top = h - t / 2
    base = _rect(b, t)
    left = Polygon(((-b / 2, -t / 2), (-b / 2 + t, -t / 2), (-w / 2 + t, top), (-w / 2, top)))
    right = Polygon(((b / 2 - t, -t / 2), (b / 2, -t / 2), (w / 2, top), (w / 2 - t, top)))
    diameter = math.hypot((w - b) / 2 + b, h)
    return ShapeGeometry((base, left, right), diameter)


def standingsticks(scale: float) -> ShapeGeometry:
    width = scale * SCENE_SIZE
    stick = _rect(2 * width / 3, 2 / 3 * BAR_THICKNESS)
    parts = tuple(Polygon(tuple(map(tuple, rotate(np.array(stick.vertices), math.radians(a)))))
                  for a in (STICKS_TILT_DEG, -STICKS_TILT_DEG))
    return ShapeGeometry(parts, width)


GEOMETRY = {"ball": ball, "bar": bar, "jar": jar, "standingsticks": standingsticks}


def rotation(angle: float) -> np.ndarray:
    """The 2×2 matrix that turns row vectors counter-clockwise by ``angle`` radians."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, s], [-s, c]])


def rotate(points: np.ndarray, angle: float) -> np.ndarray:
    """Rotate N×2 points counter-clockwise by ``angle`` radians about the origin."""
    return points @ rotation(angle)


def world_parts(geometry: ShapeGeometry, position, angle: float):
    """Parts moved to world coordinates: ('circle', centre(2,), radius) or ('poly', vertices(N,2))."""
    pos = np.array(position, dtype=np.float64)  # a copy: a circle's centre may be this array
    turn = rotation(angle)
    out = []
    for part, points in zip(geometry.parts, geometry.local_points):
        if isinstance(part, Circle):
            # A centred circle turns into ±0, which leaves the position as it is: skip the product.
            centre = pos if part.centre == (0.0, 0.0) else (points @ turn)[0] + pos
            out.append(("circle", centre, part.radius))
        else:
            out.append(("poly", points @ turn + pos, None))
    return out


def local_bounds(geometry: ShapeGeometry, angle: float) -> tuple[float, float, float, float]:
    """Axis-aligned (left, right, bottom, top) of the shape rotated by ``angle``, origin at 0."""
    xs, ys = [], []
    for kind, pts, radius in world_parts(geometry, (0.0, 0.0), angle):
        if kind == "circle":
            xs += [pts[0] - radius, pts[0] + radius]
            ys += [pts[1] - radius, pts[1] + radius]
        else:
            xs += list(pts[:, 0])
            ys += list(pts[:, 1])
    return min(xs), max(xs), min(ys), max(ys)


def polygon_centroid_and_area(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    x, y = vertices[:, 0], vertices[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    centroid = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)
    return centroid, area


def centre_of_mass(geometry: ShapeGeometry) -> np.ndarray:
    """Centre of mass in the local frame, for uniform density."""
    total, moment = 0.0, np.zeros(2)
    for part in geometry.parts:
        if isinstance(part, Circle):
            area, c = math.pi * part.radius ** 2, np.array(part.centre)
        else:
            c, area = polygon_centroid_and_area(np.array(part.vertices))
        total += area
        moment += area * c
    return moment / total
