"""Object states → pixels: drawing a scene's objects at predicted states.

The seed paper scores object-model rollouts with pixel classifiers and measures their FPA on frames
("we experiment with pixel-based classifiers on object-based forward-prediction models by rendering
the object-based state to pixels first", §3.3; reference notes §1.6), so every forward model in the
graph returns K×τ′×256×256 colour codes, object models included.

A state row (``phyre_bench.world.feature_row``) gives an object's centre of mass and angle; the
simulator draws a body from its *origin* (a ball's or bar's centre, a jar's base centre), so

    origin = com − rotate(local centre of mass, angle).

The geometry and colour of each row come either from the task (``task_objects``: exact, used in the
graph, where static objects are drawn where the task put them) or from the row's own features
(``feature_objects``: shape one-hot, diameter and colour fully determine PHYRE's shapes, used in
validation, whose batches carry no task). Objects are drawn in row order, scene objects then the red
ball, as ``World.render`` draws them, so overlaps resolve the same way.

Rendering the simulator's own features reproduced its frames exactly for one task of each of the 25
templates of the spec task set (two actions each, 503 frames, both geometry sources). Exactness is
not guaranteed: features are float32, about 1e-5 px off, which flips a pixel whose centre lies on an
edge. The phyre set has one in the tests' four templates: 00000:000's green ball at x = 89.6, y = 58.7
(r = 7.5) has pixel (87.5, 51.5) at exactly r, and the float32 row leaves it out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from phyre_bench import shapes
from phyre_bench.constants import BLACK, PURPLE, RED, SCENE_SIZE, SHAPES
from phyre_bench.creator import Task
from phyre_bench.render import Canvas

STATIC_COLORS = (PURPLE, BLACK)  # PHYRE's static bodies, and only those, have these colours


@dataclass(frozen=True)
class DrawnObject:
    geometry: shapes.ShapeGeometry
    color: int
    local_com: np.ndarray  # (2,) centre of mass in the body frame, px
    fixed_pose: tuple[float, float, float] | None = None  # static: (x, y, angle) of the origin


def _drawn(geometry: shapes.ShapeGeometry, color: int, fixed_pose=None) -> DrawnObject:
    return DrawnObject(geometry, color, shapes.centre_of_mass(geometry), fixed_pose)


def red_ball_radius(task: Task, action) -> float:
    """The quantised radius (px) of the action's red ball, as the simulator places it."""
    from phyre_bench.world import check_action  # the simulator's rule; serving never needs it

    ball, reason = check_action(task, action)
    if ball is None:
        raise ValueError(f"action {np.asarray(action).tolist()} is invalid: {reason}")
    return float(ball[2])


def task_objects(task: Task, ball_radius: float | None) -> list[DrawnObject]:
    """The task's objects in state-row order, then the red ball (if ``ball_radius``)."""
    out = [_drawn(obj.geometry, obj.color, None if obj.dynamic else (obj.x, obj.y, obj.angle))
           for obj in task.objects]
    if ball_radius is not None:
        red = shapes.ShapeGeometry((shapes.Circle(ball_radius),), 2 * ball_radius)
        out.append(_drawn(red, RED))
    return out


def geometry_from_row(row: np.ndarray) -> shapes.ShapeGeometry:
    """A state row's shape, rebuilt from its shape one-hot and featurised diameter (px)."""
    shape = SHAPES[int(np.argmax(row[4:8]))]
    diameter = float(row[3]) * SCENE_SIZE
    if shape == "ball":
        # Radii are whole (the red ball) or whole + 0.5 (scene balls): 2r is an integer.
        radius = round(diameter) / 2
        return shapes.ShapeGeometry((shapes.Circle(radius),), 2 * radius)
    if shape == "bar":  # diameter = hypot(width, thickness)
        width = math.sqrt(max(diameter ** 2 - shapes.BAR_THICKNESS ** 2, 0.0))
        return shapes.bar(width / SCENE_SIZE)
    if shape == "jar":  # diameter = hypot(0.9 · top width, height) = 1.25 · height
        return shapes.jar(diameter / 1.25 / SCENE_SIZE)
    return shapes.standingsticks(diameter / SCENE_SIZE)  # diameter = width


def feature_objects(rows: np.ndarray) -> list[DrawnObject | None]:
    """N×14 state rows (one frame) → what to draw for each row; None for padding rows.

    Static objects are drawn at the pose these rows give (static rows never change)."""
    out = []
    for row in np.asarray(rows, np.float64):
        if not row[4:8].any():
            out.append(None)
            continue
        geometry = geometry_from_row(row)
        color = int(np.argmax(row[8:14])) + 1
        drawn = _drawn(geometry, color)
        if color in STATIC_COLORS:
            angle = row[2] * 2 * math.pi
            origin = row[:2] * SCENE_SIZE - shapes.rotate(drawn.local_com[None], angle)[0]
            drawn = DrawnObject(geometry, color, drawn.local_com, (origin[0], origin[1], angle))
        out.append(drawn)
    return out


def render_states(objects: list[DrawnObject | None], states: np.ndarray) -> np.ndarray:
    """Objects (one per state row) and T×N×14 states → T×256×256 uint8 colour codes."""
    states = np.asarray(states, np.float64)
    if states.shape[1] < len(objects):
        raise ValueError(f"{len(objects)} objects but states have {states.shape[1]} rows")
    frames = np.zeros((len(states), SCENE_SIZE, SCENE_SIZE), np.uint8)
    for t, rows in enumerate(states):
        canvas = Canvas()
        for obj, row in zip(objects, rows):
            if obj is None:
                continue
            if obj.fixed_pose is not None:
                x, y, angle = obj.fixed_pose
                origin = (x, y)
            else:
                angle = row[2] * 2 * math.pi
                origin = row[:2] * SCENE_SIZE - shapes.rotate(obj.local_com[None], angle)[0]
            canvas.draw(shapes.world_parts(obj.geometry, origin, angle), obj.color)
        frames[t] = canvas.image
    return frames


def render_task_states(task: Task, action, states: np.ndarray) -> np.ndarray:
    """One action's T×N×14 states (rows: the task's objects, then the red ball) → T×256×256."""
    return render_states(task_objects(task, red_ball_radius(task, action)), states)


def render_feature_states(states: np.ndarray) -> np.ndarray:
    """T×N×14 states, geometry read from the first frame's rows → T×256×256 (no task needed)."""
    return render_states(feature_objects(states[0]), states)
