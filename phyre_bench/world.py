"""The pymunk world and the simulation loop with PHYRE's solved rule (spec §1.2, §1.3).

``simulate(task, action)`` is the one entry point. A status-only simulation stops as soon as the outcome
is decided: the goal held for 180 consecutive steps, or every dynamic body is asleep (pymunk sleeps a
body group that stayed idle for 0.5 s, as Box2D does; a sleeping world with no awake body can never
move again, so the rest of the 1000 steps is known without simulating it). Frames and features after
such a freeze are copies of the frozen state, so early stopping never changes any output.
"""
from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass, field

import numpy as np
import pymunk

# The raw Chipmunk calls: pymunk's Space.step wrapper costs 4x the step itself for our small scenes.
# We never add or remove anything during a simulation, which is all the wrapper handles.
from pymunk._chipmunk import lib as chipmunk

from . import actions as act
from . import shapes
from .constants import (
    ANGULAR_DAMPING,
    BALL_TOUCH_THRESHOLD,
    DEFAULT_STRIDE,
    DENSITY,
    DT,
    FEATURE_SIZE,
    GRAVITY,
    INVALID,
    MAX_STEPS,
    NOT_SOLVED,
    RED,
    SCENE_SIZE,
    SHAPE_ELASTICITY,
    SHAPE_FRICTION,
    SHAPES,
    SOLVED,
    SOLVER_ITERATIONS,
    STEPS_FOR_SOLUTION,
    WALL_THICKNESS,
)
from .creator import ObjectSpec, Task
from .render import Canvas

SLEEP_TIME = 0.5  # s, Box2D's time to sleep
IDLE_SPEED = abs(GRAVITY) * DT  # px/s, Chipmunk's default idle speed for this gravity
COLLISION_SLOP = 0.05  # px allowed overlap; Box2D's linear slop is 0.03 px
DAMPING_EVERY = 10  # steps between angular-damping updates (compounded factor); on the steps
# in between at phase 0 the loop checks whether everything is asleep
GOAL_A, GOAL_B = 1, 2  # pymunk collision types of the two goal bodies


def _wall_parts():
    s, t = SCENE_SIZE, WALL_THICKNESS
    boxes = [(-t, -t, s + t, 0), (-t, -t, 0, s + t), (-t, s, s + t, s + t), (s, -t, s + t, s + t)]
    return [("poly", np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], float), None)
            for x0, y0, x1, y1 in boxes]


WALL_PARTS = _wall_parts()


@dataclass
class Simulation:
    """Result of one simulation. ``frames``: T×256×256 uint8 colour codes (row 0 = bottom);
    ``features``: T×N×14 float32, scene objects in order then the red ball."""

    status: int
    frames: np.ndarray | None = None
    features: np.ndarray | None = None
    steps: int = 0
    reason: str = ""


@dataclass
class CompiledScene:
    """Per-task data computed once: geometry, occluders for the validity check, initial features."""

    task: Task
    geometries: list[shapes.ShapeGeometry]
    occluders: list = field(default_factory=list)
    occluder_lists: list = field(default_factory=list)  # the same as plain Python lists
    features: np.ndarray | None = None  # N×14 initial features of the scene objects

    @property
    def ball_ball_goal(self) -> bool:
        return all(self.task.objects[i].shape == "ball" for i in self.task.goal)


def feature_row(shape: str, color: int, com, angle: float, diameter: float) -> np.ndarray:
    row = np.zeros(FEATURE_SIZE, dtype=np.float32)
    row[0], row[1] = com[0] / SCENE_SIZE, com[1] / SCENE_SIZE
    row[2] = (angle % (2 * math.pi)) / (2 * math.pi)
    row[3] = diameter / SCENE_SIZE
    row[4 + SHAPES.index(shape)] = 1.0
    row[8 + color - 1] = 1.0
    return row


_COMPILED: "weakref.WeakKeyDictionary[Task, CompiledScene]" = weakref.WeakKeyDictionary()


def compile_scene(task: Task) -> CompiledScene:
    """Compiled once per Task object (tasks are not edited after they are built)."""
    scene = _COMPILED.get(task)
    if scene is None:
        scene = _COMPILED[task] = _compile(task)
    return scene


def _compile(task: Task) -> CompiledScene:
    geoms = [o.geometry for o in task.objects]
    occluders = list(WALL_PARTS)
    rows = []
    for obj, geom in zip(task.objects, geoms):
        occluders += shapes.world_parts(geom, (obj.x, obj.y), obj.angle)
        com = shapes.rotate(shapes.centre_of_mass(geom)[None], obj.angle)[0] + (obj.x, obj.y)
        rows.append(feature_row(obj.shape, obj.color, com, obj.angle, geom.diameter))
    as_lists = [(kind, pts.tolist(), radius) for kind, pts, radius in occluders]
    return CompiledScene(task, geoms, occluders, as_lists, np.stack(rows))


def check_action(task: Task, action) -> tuple[np.ndarray | None, str]:
    """(quantised ball x, y, r) or (None, reason) for one action."""
    reason = act.mapping_reasons(action)[0]
    if reason:
        return None, reason
    ball = act.quantise(act.to_pixels(action))[0]
    if act.occludes_one(ball[0], ball[1], ball[2], compile_scene(task).occluder_lists):
        return None, "ball overlaps a scene object"
    return ball, ""


def valid_mask(task: Task, actions) -> np.ndarray:
    """Vectorised validity (mapping + occlusion) of N actions for one task."""
    actions = np.asarray(actions, dtype=np.float64).reshape(-1, 3)
    ok = act.mapping_reasons(actions) == ""
    if ok.any():
        balls = act.quantise(act.to_pixels(actions[ok]))
        ok[np.flatnonzero(ok)] = ~act.occludes(balls, compile_scene(task).occluders)
    return ok


def _set_material(shape: pymunk.Shape, collision_type: int, density: float | None) -> None:
    # The same as pymunk's property setters, without their per-attribute Python checks.
    ptr = shape._shape
    chipmunk.cpShapeSetFriction(ptr, SHAPE_FRICTION)
    chipmunk.cpShapeSetElasticity(ptr, SHAPE_ELASTICITY)
    chipmunk.cpShapeSetCollisionType(ptr, collision_type)
    if density is not None:
        chipmunk.cpShapeSetDensity(ptr, density)


class World:
    """A pymunk space holding one task plus an optional red ball."""

    def __init__(self, task: Task, ball: np.ndarray | None = None):
        self.task, self.scene = task, compile_scene(task)
        space = self.space = pymunk.Space()
        space.gravity = (0.0, GRAVITY)
        space.iterations = SOLVER_ITERATIONS
        space.sleep_time_threshold = SLEEP_TIME
        space.idle_speed_threshold = IDLE_SPEED
        space.collision_slop = COLLISION_SLOP
        for kind, pts, _ in WALL_PARTS:
            self._add_static_poly(pts)
        self.bodies: list[pymunk.Body] = []
        self.specs: list[tuple[ObjectSpec, shapes.ShapeGeometry]] = []
        for i, (obj, geom) in enumerate(zip(task.objects, self.scene.geometries)):
            ctype = GOAL_A if i == task.goal[0] else GOAL_B if i == task.goal[1] else 0
            self._add_body(obj, geom, ctype)
        if ball is not None:
            red = ObjectSpec("ball", 0.0, True, float(ball[0]), float(ball[1]), 0.0, RED)
            geom = shapes.ShapeGeometry((shapes.Circle(float(ball[2])),), 2 * float(ball[2]))
            self._add_body(red, geom, 0)
        self.dynamic = [b for b in self.bodies if b.body_type == pymunk.Body.DYNAMIC]
        self._dynamic_ptrs = [b._body for b in self.dynamic]
        self.touching = 0
        self.ball_ball = self.scene.ball_ball_goal
        if self.ball_ball:
            i, j = task.goal
            self._goal_ptrs = (self.bodies[i]._body, self.bodies[j]._body)
            self._touch_distance = (self.specs[i][1].parts[0].radius + self.specs[j][1].parts[0].radius
                                    + BALL_TOUCH_THRESHOLD)
        else:
            space.on_collision(GOAL_A, GOAL_B, begin=self._begin, separate=self._separate)

    def step(self) -> None:
        # The first step goes through pymunk, which validates the bodies; later steps call
        # Chipmunk directly (this instance attribute shadows the method).
        self.space.step(DT)
        self.step = functools.partial(chipmunk.cpSpaceStep, self.space._space, DT)

    def _begin(self, arbiter, space, data):
        self.touching += 1

    def _separate(self, arbiter, space, data):
        self.touching -= 1

    def _add_static_poly(self, pts):
        shape = pymunk.Poly(self.space.static_body, [tuple(p) for p in pts])
        _set_material(shape, 0, None)
        self.space.add(shape)

    def _add_body(self, obj: ObjectSpec, geom: shapes.ShapeGeometry, ctype: int):
        body = pymunk.Body(body_type=pymunk.Body.DYNAMIC if obj.dynamic else pymunk.Body.STATIC)
        body.position, body.angle = (obj.x, obj.y), obj.angle
        parts = []
        for part in geom.parts:
            if isinstance(part, shapes.Circle):
                shape = pymunk.Circle(body, part.radius, part.centre)
            else:
                shape = pymunk.Poly(body, part.vertices)
            _set_material(shape, ctype, DENSITY if obj.dynamic else None)
            parts.append(shape)
        self.space.add(body, *parts)
        self.bodies.append(body)
        self.specs.append((obj, geom))

    # --- state ------------------------------------------------------------------------------
    def goal_holds(self) -> bool:
        if self.ball_ball:
            a = chipmunk.cpBodyGetPosition(self._goal_ptrs[0])
            b = chipmunk.cpBodyGetPosition(self._goal_ptrs[1])
            return math.hypot(a.x - b.x, a.y - b.y) < self._touch_distance
        return self.touching > 0

    def frozen(self) -> bool:
        return all(chipmunk.cpBodyIsSleeping(b) for b in self._dynamic_ptrs)

    def damp_rotation(self, steps: int) -> None:
        """Box2D's angular damping, compounded over ``steps`` steps. Idle bodies are skipped: setting
        a velocity wakes a body, and a body below the idle speed is about to sleep."""
        factor = (1.0 + DT * ANGULAR_DAMPING) ** -steps
        for ptr in self._dynamic_ptrs:
            if (not chipmunk.cpBodyIsSleeping(ptr) and chipmunk.cpBodyKineticEnergy(ptr)
                    > chipmunk.cpBodyGetMass(ptr) * IDLE_SPEED ** 2):
                chipmunk.cpBodySetAngularVelocity(ptr,
                                                  chipmunk.cpBodyGetAngularVelocity(ptr) * factor)

    def features(self) -> np.ndarray:
        rows = self.scene.features.copy()
        out = [rows]
        for i, (body, (obj, geom)) in enumerate(zip(self.bodies, self.specs)):
            if body.body_type != pymunk.Body.DYNAMIC:
                continue
            com = body.local_to_world(body.center_of_gravity)
            row = feature_row(obj.shape, obj.color, com, body.angle, geom.diameter)
            if i < len(rows):
                rows[i] = row
            else:
                out.append(row[None])
        return np.concatenate(out)

    def render(self) -> np.ndarray:
        canvas = Canvas()
        for body, (obj, geom) in zip(self.bodies, self.specs):
            canvas.draw(shapes.world_parts(geom, body.position, body.angle), obj.color)
        return canvas.image


def simulate(task: Task, action=None, *, stride: int = DEFAULT_STRIDE, frames: bool = False,
             features: bool = False, early_stop: bool = True,
             max_steps: int = MAX_STEPS) -> Simulation:
    """Simulate ``task`` with the tier-B ``action`` (None: no ball). Deterministic."""
    ball = None
    if action is not None:
        ball, reason = check_action(task, action)
        if ball is None:
            return Simulation(INVALID, reason=reason)
    return run_world(World(task, ball), stride=stride, frames=frames, features=features,
                     early_stop=early_stop, max_steps=max_steps)


def run_world(world: World, *, stride: int = DEFAULT_STRIDE, frames: bool = False,
              features: bool = False, early_stop: bool = True,
              max_steps: int = MAX_STEPS) -> Simulation:
    """The step loop: record every ``stride`` steps, stop when solved or (early_stop) frozen."""
    if stride < 1:
        raise ValueError("stride must be >= 1")
    frame_list, feature_list = [], []
    streak = 0
    status, last_step = NOT_SOLVED, max_steps - 1
    record = frames or features
    holds = world.goal_holds
    for step in range(max_steps):
        world.step()
        if record and step % stride == 0:
            if frames:
                frame_list.append(world.render())
            if features:
                feature_list.append(world.features())
        streak = streak + 1 if holds() else 0
        if streak >= STEPS_FOR_SOLUTION:
            status, last_step = SOLVED, step
            break
        phase = step % DAMPING_EVERY
        if phase == DAMPING_EVERY - 1:
            world.damp_rotation(DAMPING_EVERY)
        elif early_stop and phase == 0 and world.frozen():
            # Nothing moves any more: the goal keeps its current truth value to the end.
            remaining = max_steps - 1 - step
            if streak and streak + remaining >= STEPS_FOR_SOLUTION:
                status, last_step = SOLVED, step + STEPS_FOR_SOLUTION - streak
            copies = sum(1 for s in range(step + 1, last_step + 1) if s % stride == 0)
            if frames and copies:
                frame_list += [world.render()] * copies
            if features and copies:
                feature_list += [world.features()] * copies
            break
    return Simulation(status,
                      np.stack(frame_list) if frames else None,
                      np.stack(feature_list).astype(np.float32) if features else None,
                      steps=step + 1)


def initial_frame(task: Task, action=None) -> np.ndarray:
    """The scene before any step (with the red ball if the action is valid)."""
    ball = None if action is None else check_action(task, action)[0]
    return World(task, ball).render()


def initial_overlaps(task: Task, tolerance: float = 0.5) -> list[tuple[int, int]]:
    """Pairs of scene objects (at least one dynamic) that overlap by more than ``tolerance`` px."""
    world = World(task)
    index = {}
    for i, body in enumerate(world.bodies):
        for shape in body.shapes:
            index[shape] = i
    pairs = set()
    for i, body in enumerate(world.bodies):
        if body.body_type != pymunk.Body.DYNAMIC:
            continue
        for shape in body.shapes:
            for hit in world.space.shape_query(shape):
                j = index.get(hit.shape)
                if j is None or j == i:
                    continue
                if any(p.distance < -tolerance for p in hit.contact_point_set.points):
                    pairs.add((min(i, j), max(i, j)))
    return sorted(pairs)
