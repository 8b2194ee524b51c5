"""PHYRE's engine as a yardstick: our tasks simulated in Box2D with PHYRE's settings.

PHYRE simulates in Box2D 2.3 (C++). This module rebuilds one of *our* scenes there, with the
settings of PHYRE's ``src/simulator`` (``thrift_box2d_conversion``, ``task_utils``,
``task_validation``; restated in ``../shared/reference/phyre-benchmark.md`` §1), so the question
"does our pymunk world behave like PHYRE's?" has an answer per action:

* 6 px per metre; gravity −9.8 m/s²; density 0.25 (dynamic fixtures), friction 0.5, restitution 0.2,
  angular damping 0.01, no linear damping; sleeping allowed (Box2D's default);
* 60 steps per second, 15 velocity and 20 position iterations, at most 1,000 steps;
* four static walls 5 px thick just outside the square (bottom, left, top, right, in that order),
  then the scene's bodies in order, then the red ball;
* solved when the goal holds for 180 consecutive steps: a touching contact between the two goal
  bodies, or for two balls, centres closer than r₁ + r₂ + 0.1 px.

It returns statuses only, and is used by ``bench/box2d_agreement.py`` and its test; nothing in the
graph depends on it.
"""
from __future__ import annotations

import math

from Box2D import b2

from . import shapes
from .constants import GREEN, INVALID, MAX_STEPS, NOT_SOLVED, PURPLE, SCENE_SIZE, SOLVED, STEPS_FOR_SOLUTION
from .creator import ObjectSpec, Task
from .world import SHIPPED_PHYSICS, Physics, World, check_action

PIXELS_PER_METRE = 6.0
GRAVITY = -9.8  # m/s²
DENSITY, FRICTION, RESTITUTION = 0.25, 0.5, 0.2
ANGULAR_DAMPING, LINEAR_DAMPING = 0.01, 0.0
TIME_STEP = 1.0 / 60.0
VELOCITY_ITERATIONS, POSITION_ITERATIONS = 15, 20
BALL_TOUCH_THRESHOLD = 0.1 / PIXELS_PER_METRE  # m
WALL_THICKNESS = 5.0  # px
# (centre x, centre y, width, height) in px of the walls, in PHYRE's order.
WALLS = [(SCENE_SIZE / 2, -WALL_THICKNESS / 2, SCENE_SIZE, WALL_THICKNESS),
         (-WALL_THICKNESS / 2, SCENE_SIZE / 2, WALL_THICKNESS, SCENE_SIZE),
         (SCENE_SIZE / 2, SCENE_SIZE + WALL_THICKNESS / 2, SCENE_SIZE, WALL_THICKNESS),
         (SCENE_SIZE + WALL_THICKNESS / 2, SCENE_SIZE / 2, WALL_THICKNESS, SCENE_SIZE)]


def _metres(pixels: float) -> float:
    return pixels / PIXELS_PER_METRE


def _add_body(world, x: float, y: float, angle: float, dynamic: bool, parts, index: int):
    """A body at (x, y) px with its parts (shapes.Circle / shapes.Polygon, in px around the origin)."""
    body = world.CreateBody(b2.bodyDef(type=b2.dynamicBody if dynamic else b2.staticBody,
                                       position=(_metres(x), _metres(y)), angle=angle,
                                       angularDamping=ANGULAR_DAMPING, linearDamping=LINEAR_DAMPING))
    body.userData = index
    for part in parts:
        if isinstance(part, shapes.Circle):
            shape = b2.circleShape(radius=_metres(part.radius),
                                   pos=(_metres(part.centre[0]), _metres(part.centre[1])))
        else:
            shape = b2.polygonShape(vertices=[(_metres(vx), _metres(vy)) for vx, vy in part.vertices])
        body.CreateFixture(b2.fixtureDef(shape=shape, density=DENSITY if dynamic else 0.0,
                                         friction=FRICTION, restitution=RESTITUTION))
    return body


def build_world(task: Task, ball=None):
    """→ (b2World, the two goal bodies). ``ball``: quantised (x, y, r) px, or None."""
    world = b2.world(gravity=(0.0, GRAVITY), doSleep=True)
    for cx, cy, w, h in WALLS:
        box = shapes.Polygon(((-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)))
        _add_body(world, cx, cy, 0.0, False, [box], -1)
    bodies = [_add_body(world, obj.x, obj.y, obj.angle, obj.dynamic, obj.geometry.parts, i)
              for i, obj in enumerate(task.objects)]
    if ball is not None:
        _add_body(world, float(ball[0]), float(ball[1]), 0.0, True,
                  [shapes.Circle(float(ball[2]))], len(task.objects))
    return world, (bodies[task.goal[0]], bodies[task.goal[1]])


def _goal_test(task: Task, goal):
    """A function telling whether the goal holds in the world's current state."""
    first, second = (task.objects[i] for i in task.goal)
    if first.shape == "ball" and second.shape == "ball":
        a, b = goal
        limit = (_metres(first.geometry.parts[0].radius) + _metres(second.geometry.parts[0].radius)
                 + BALL_TOUCH_THRESHOLD)

        def close() -> bool:
            pa, pb = a.position, b.position
            return math.hypot(pa[0] - pb[0], pa[1] - pb[1]) < limit
        return close
    a, other = goal[0], goal[1].userData

    def touching() -> bool:
        return any(edge.other.userData == other and edge.contact.touching for edge in a.contacts)
    return touching


def simulate_status(task: Task, action=None, max_steps: int = MAX_STEPS) -> tuple[int, int]:
    """(status, steps simulated) of ``action`` (None: no ball) on ``task`` in Box2D."""
    ball = None
    if action is not None:
        ball, _ = check_action(task, action)
        if ball is None:
            return INVALID, 0
    world, goal = build_world(task, ball)
    holds = _goal_test(task, goal)
    streak = 0
    for step in range(max_steps):
        world.Step(TIME_STEP, VELOCITY_ITERATIONS, POSITION_ITERATIONS)
        streak = streak + 1 if holds() else 0
        if streak >= STEPS_FOR_SOLUTION:
            return SOLVED, step + 1
    return NOT_SOLVED, max_steps


def free_fall(steps: int = 60, physics: Physics = SHIPPED_PHYSICS) -> dict:
    """Pixels a green ball falls from rest in ``steps`` steps with nothing to hit, as our engine
    with ``physics`` reports it and as Box2D does: the integrators alone."""
    task = Task("free-fall", [ObjectSpec("ball", 0.04, True, 128.0, 200.0, 0.0, GREEN),
                              ObjectSpec("bar", 0.5, False, 128.0, 10.0, 0.0, PURPLE)], (0, 1))
    ours = World(task, physics=physics)
    for _ in range(steps):
        ours.step()
    theirs, goal = build_world(task)
    for _ in range(steps):
        theirs.Step(TIME_STEP, VELOCITY_ITERATIONS, POSITION_ITERATIONS)
    return {"steps": steps, "ours_px": 200.0 - ours.pose(ours.bodies[0])[1],
            "box2d_px": 200.0 - goal[0].position[1] * PIXELS_PER_METRE}
