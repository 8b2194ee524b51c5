"""The pymunk world and the simulation loop with PHYRE's solved rule (spec §1.2, §1.3).

``simulate(task, action)`` is the one entry point. A status-only simulation stops as soon as the outcome
is decided: the goal held for 180 consecutive steps, or every dynamic body is asleep (pymunk sleeps a
body group that stayed idle for 0.5 s, as Box2D does; a sleeping world with no awake body can never
move again, so the rest of the 1000 steps is known without simulating it). Frames and features after
such a freeze are copies of the frozen state, so early stopping never changes any output.
"""
from __future__ import annotations

import collections
import functools
import math
import threading
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

# Raw Chipmunk through pymunk's bindings: pymunk's Python wrappers cost more than building and
# stepping our small scenes themselves, and we never add or remove anything during a simulation.
from pymunk._chipmunk import ffi
from pymunk._chipmunk import lib as chipmunk

from . import actions as act
from . import native, shapes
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
    PIXELS_PER_METER,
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
from .render import Canvas, Shapes


@dataclass(frozen=True)
class Physics:
    """Chipmunk's settings of a world. ``SHIPPED_PHYSICS`` is what every task, cache and result
    here was made with; other values exist to measure, with ``bench/box2d_agreement.py``, how far
    each setting moves our engine toward PHYRE's Box2D (``BOX2D_LIKE``: Box2D's own tolerances)."""

    iterations: int = SOLVER_ITERATIONS  # velocity iterations (Box2D: 15, plus 20 for positions)
    sleep_time: float = 0.5  # s idle before a body sleeps (Box2D: 0.5)
    idle_speed: float = abs(GRAVITY) * DT  # px/s, Chipmunk's default for this gravity (Box2D: 0.06)
    collision_slop: float = 0.05  # px of overlap allowed (Box2D's linear slop: 0.03)
    polygon_radius: float = 0.0  # px of skin around polygons (Box2D's b2_polygonRadius: 0.06)
    bounce_threshold: float = 0.0  # px/s: slower impacts do not bounce (Box2D: 1 m/s = 6)
    # The share of an overlap left after 1 s of Chipmunk's bias-velocity correction; None keeps
    # Chipmunk's default (0.9 ** 60 in single precision, 0.001797). Box2D's position iterations
    # move bodies apart by 0.2 of the overlap per step (b2_baumgarte): 0.8 ** 60 is left after 1 s.
    collision_bias: float | None = None
    # Report bodies after the position update that opens the next step (see World.pose): Box2D's
    # order, which moves a body with the velocity of the step just taken.
    read_ahead: bool = False


SHIPPED_PHYSICS = Physics()
BOX2D_LIKE = Physics(idle_speed=0.01 * PIXELS_PER_METER, collision_slop=0.005 * PIXELS_PER_METER,
                     polygon_radius=0.01 * PIXELS_PER_METER,
                     bounce_threshold=1.0 * PIXELS_PER_METER, read_ahead=True)
DAMPING_EVERY = 10  # steps between angular-damping updates (compounded factor); on the steps
# in between at phase 0 the loop checks whether everything is asleep
BLOCK_DAMPING = (1.0 + DT * ANGULAR_DAMPING) ** -DAMPING_EVERY
GOAL_A, GOAL_B = 1, 2  # pymunk collision types of the two goal bodies
ANY_TYPE = int(ffi.cast("uintptr_t", ~0))  # Chipmunk's CP_WILDCARD_COLLISION_TYPE


def address(pointer) -> int:
    """A pymunk cffi pointer (a cpSpace, a cpBody, a function) as an integer."""
    return int(ffi.cast("uintptr_t", pointer))


# The compiled step loop's view of pymunk's Chipmunk (None without the compiled loop).
CHIPMUNK_API = native.chipmunk_api(lambda name: address(ffi.addressof(chipmunk, name))) \
    if native.lib else None


def _wall_parts():
    s, t = SCENE_SIZE, WALL_THICKNESS
    boxes = [(-t, -t, s + t, 0), (-t, -t, 0, s + t), (-t, s, s + t, s + t), (s, -t, s + t, s + t)]
    return [("poly", np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], float), None)
            for x0, y0, x1, y1 in boxes]


WALL_PARTS = _wall_parts()
WALL_VERTICES = [ffi.new("cpVect[]", pts.tolist()) for _, pts, _ in WALL_PARTS]


@dataclass
class Simulation:
    """Result of one simulation. ``frames``: T×R×R uint8 colour codes (row 0 = bottom; R = the
    resolution asked for, 256 by default);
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
    occluder_boxes: list = field(default_factory=list)  # (left, right, bottom, top) of each occluder
    features: np.ndarray | None = None  # N×14 initial features of the scene objects
    recipes: list = field(default_factory=list)  # how World builds each object (see _recipe)
    # World._moving_layout's, with the ball and without it
    moving_layouts: dict = field(default_factory=dict)
    compiled_recipes: tuple | None = None  # the recipes as native.c reads them, on first use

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
STATIC_LAYERS = 64  # scenes whose static layers are kept (World.static_layer)
_STATIC_LAYERS: collections.OrderedDict = collections.OrderedDict()  # (scene id, px) → (scene, Canvas)
_STATIC_LOCK = threading.Lock()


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
    recipes = [_recipe(obj, geom, GOAL_A if i == task.goal[0] else GOAL_B if i == task.goal[1] else 0)
               for i, (obj, geom) in enumerate(zip(task.objects, geoms))]
    boxes = [(pts[0] - radius, pts[0] + radius, pts[1] - radius, pts[1] + radius) if kind == "circle"
             else (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
             for kind, pts, radius in occluders]
    return CompiledScene(task, geoms, occluders, as_lists, [tuple(map(float, box)) for box in boxes],
                         np.stack(rows), recipes)


def _recipe(obj: ObjectSpec, geom: shapes.ShapeGeometry, collision_type: int):
    """(spec, geometry, collision type, parts): a part is (vertex count, cpVect array, None, None)
    for a polygon and (0, None, radius, centre) for a circle, ready for Chipmunk's constructors."""
    parts = [(0, None, part.radius, part.centre) if isinstance(part, shapes.Circle)
             else (len(part.vertices), ffi.new("cpVect[]", part.vertices), None, None)
             for part in geom.parts]
    return obj, geom, collision_type, parts


def check_action(task: Task, action) -> tuple[np.ndarray | None, str]:
    """(quantised ball x, y, r) or (None, reason) for one action."""
    ball, reason = act.quantised_ball(action)
    if ball is None:
        return None, reason
    x, y, r = ball
    scene = compile_scene(task)
    # Only occluders whose box comes within the radius can overlap the ball: a centre farther than
    # r + 1 px from a box is outside the part and farther than r from all of its edges.
    reach = r + 1.0
    near = [part for part, (left, right, bottom, top) in zip(scene.occluder_lists, scene.occluder_boxes)
            if left - reach < x < right + reach and bottom - reach < y < top + reach]
    if act.occludes_one(x, y, r, near):
        return None, "ball overlaps a scene object"
    return np.array(ball), ""


def valid_mask(task: Task, actions) -> np.ndarray:
    """Vectorised validity (mapping + occlusion) of N actions for one task."""
    actions = np.asarray(actions, dtype=np.float64).reshape(-1, 3)
    ok = act.mapping_reasons(actions) == ""
    if ok.any():
        balls = act.quantise(act.to_pixels(actions[ok]))
        ok[np.flatnonzero(ok)] = ~act.occludes(balls, compile_scene(task).occluders)
    return ok


# The transform pymunk's Poly passes by default; vertices go through it unchanged.
IDENTITY = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def _set_material(shape, collision_type: int, density: float | None) -> None:
    chipmunk.cpShapeSetFriction(shape, SHAPE_FRICTION)
    chipmunk.cpShapeSetElasticity(shape, SHAPE_ELASTICITY)
    chipmunk.cpShapeSetCollisionType(shape, collision_type)
    if density is not None:
        chipmunk.cpShapeSetDensity(shape, density)


class GoalEvents(list):
    """+step / -step (1-based) of each goal contact's begin / end, and in ``pending[0]`` how many
    came since the compiled loop last judged them (it reads that, not the list)."""

    __slots__ = ("pending",)

    def __init__(self):
        super().__init__()
        self.pending = native.ffi.new("int[1]") if native.lib else [0]


@ffi.callback("void(cpArbiter *, cpSpace *, void *)")
def _goal_contact_begins(arbiter, space, events):
    events = ffi.from_handle(events)
    events.append(chipmunk.cpSpaceGetTimestamp(space))
    events.pending[0] += 1


@ffi.callback("void(cpArbiter *, cpSpace *, void *)")
def _goal_contact_ends(arbiter, space, events):
    events = ffi.from_handle(events)
    events.append(-chipmunk.cpSpaceGetTimestamp(space))
    events.pending[0] += 1


@ffi.callback("void(cpArbiter *, cpSpace *, void *)")
def _slow_impacts_do_not_bounce(arbiter, space, threshold):
    """Box2D's b2_velocityThreshold: a contact whose points approach slower than the threshold
    (px/s) gets no restitution. Judged when the contact begins, as Chipmunk keeps the arbiter's
    restitution for the contact's life (Box2D judges every step)."""
    first, second = ffi.new("cpBody **"), ffi.new("cpBody **")
    chipmunk.cpArbiterGetBodies(arbiter, first, second)
    a, b = first[0], second[0]
    points = chipmunk.cpArbiterGetContactPointSet(arbiter)
    pa, pb = chipmunk.cpBodyGetPosition(a), chipmunk.cpBodyGetPosition(b)
    va, vb = chipmunk.cpBodyGetVelocity(a), chipmunk.cpBodyGetVelocity(b)
    wa, wb = chipmunk.cpBodyGetAngularVelocity(a), chipmunk.cpBodyGetAngularVelocity(b)
    normal, fastest = points.normal, 0.0
    for k in range(points.count):
        point = points.points[k]
        ra_x, ra_y = point.pointA.x - pa.x, point.pointA.y - pa.y
        rb_x, rb_y = point.pointB.x - pb.x, point.pointB.y - pb.y
        # Relative velocity of the two contact points, b's minus a's (v + ω × r for each).
        dvx = (vb.x - wb * rb_y) - (va.x - wa * ra_y)
        dvy = (vb.y + wb * rb_x) - (va.y + wa * ra_x)
        fastest = max(fastest, -(dvx * normal.x + dvy * normal.y))  # approach speed along the normal
    if fastest < ffi.from_handle(threshold):
        chipmunk.cpArbiterSetRestitution(arbiter, 0.0)


def _free_space(space, bodies, shapes, handles) -> None:
    # The space first: freeing it wakes its bodies, which touches their shapes. ``handles`` (the
    # goal's contact events, the bounce threshold) stay alive until here, as Chipmunk may call
    # back while it frees.
    chipmunk.cpSpaceFree(space)
    for shape in shapes:
        chipmunk.cpShapeFree(shape)
    for body in bodies:
        chipmunk.cpBodyFree(body)


def _ball_recipe(ball: np.ndarray):
    radius = float(ball[2])
    red = ObjectSpec("ball", 0.0, True, float(ball[0]), float(ball[1]), 0.0, RED)
    return _recipe(red, shapes.ShapeGeometry((shapes.Circle(radius),), 2 * radius), 0)


def _add_objects(space, recipes, skin: float) -> tuple[list, list]:
    """World's objects built with one cffi call per Chipmunk call (without the compiled code):
    → (bodies, shapes), cpBody * and cpShape * in order."""
    new_poly, new_circle, add_shape = chipmunk.cpPolyShapeNew, chipmunk.cpCircleShapeNew, \
        chipmunk.cpSpaceAddShape
    set_friction, set_elasticity = chipmunk.cpShapeSetFriction, chipmunk.cpShapeSetElasticity
    set_type, set_density = chipmunk.cpShapeSetCollisionType, chipmunk.cpShapeSetDensity
    bodies, all_shapes = [], []
    for obj, _, ctype, parts in recipes:
        dynamic = obj.dynamic
        body = chipmunk.cpBodyNew(0.0, 0.0) if dynamic else chipmunk.cpBodyNewStatic()
        chipmunk.cpBodySetPosition(body, (obj.x, obj.y))
        chipmunk.cpBodySetAngle(body, obj.angle)
        made = []
        for count, vertices, radius, centre in parts:
            shape = new_poly(body, count, vertices, IDENTITY, skin) if count \
                else new_circle(body, radius, centre)
            # _set_material, inlined: this loop runs for every shape of every simulation.
            set_friction(shape, SHAPE_FRICTION)
            set_elasticity(shape, SHAPE_ELASTICITY)
            set_type(shape, ctype)
            if dynamic:
                set_density(shape, DENSITY)
            made.append(shape)
        chipmunk.cpSpaceAddBody(space, body)
        for shape in made:
            add_shape(space, shape)
        bodies.append(body)
        all_shapes += made
    return bodies, all_shapes


def _compiled_recipes(objects) -> tuple:
    """(dynamic, (x, y, angle), collision type, parts as in ``_recipe``) of each object, as
    native.c's ``object_recipes`` (the struct and the arrays it points into, which must live as
    long as it does), with its object and part counts."""
    nffi = native.ffi
    parts = [part for *_, object_parts in objects for part in object_parts]
    vertices = [value for count, cp_vertices, _, _ in parts if count
                for vertex in cp_vertices for value in (vertex.x, vertex.y)]
    circles = [value for count, _, radius, centre in parts
               for value in ((0.0, 0.0, 0.0) if count else (radius, centre[0], centre[1]))]
    arrays = {
        "dynamic": nffi.new("int[]", [int(dynamic) for dynamic, *_ in objects]),
        "poses": nffi.new("double[]", [value for _, pose, _, _ in objects for value in pose]),
        "collision_types": nffi.new("uintptr_t[]", [ctype for _, _, ctype, _ in objects]),
        "part_end": nffi.new("int[]", np.cumsum([len(p) for *_, p in objects]).tolist()),
        "vertex_counts": nffi.new("int[]", [part[0] for part in parts]),
        "vertices": nffi.new("double[]", vertices) if vertices else nffi.NULL,
        "circles": nffi.new("double[]", circles)}
    struct = nffi.new("object_recipes *", {"n_objects": len(objects), **arrays})
    return (struct, arrays), len(objects), len(parts)


# The walls as native.c builds them: a static body at the origin with four boxes. (Python's builder
# sets no pose and adds the body before it makes the shapes: neither changes the space, which
# numbers shapes as they are added.)
_WALLS = (False, (0.0, 0.0, 0.0), 0, [(4, vertices, None, None) for vertices in WALL_VERTICES])


def _add_objects_compiled(space, scene: CompiledScene, ball_recipe, skin: float) -> tuple:
    """The walls and World's objects built by native.c's ``add_objects``, the same calls in the
    same order: → (bodies, shapes), their addresses in order (uintptr_t arrays)."""
    if scene.compiled_recipes is None:
        scene.compiled_recipes = _compiled_recipes(
            [_WALLS] + [(obj.dynamic, (obj.x, obj.y, obj.angle), ctype, parts)
                        for obj, _, ctype, parts in scene.recipes])
    (objects, _), n_objects, n_parts = scene.compiled_recipes
    extra = ball_recipe is not None
    nffi = native.ffi
    bodies = nffi.new(_ADDRESSES, n_objects + extra)
    made = nffi.new(_ADDRESSES, n_parts + extra)
    at = nffi.cast("void *", address(space))
    native.lib.add_objects(CHIPMUNK_API, at, objects, skin, SHAPE_FRICTION, SHAPE_ELASTICITY,
                           DENSITY, bodies, made)
    if extra:  # one dynamic circle: only its place and size are its own
        obj, _, _, ((_, _, radius, centre),) = ball_recipe
        poses = nffi.new(_TRIPLE, (obj.x, obj.y, obj.angle))
        circle = nffi.new(_TRIPLE, (radius, centre[0], centre[1]))
        ball = nffi.new(_RECIPES, {"n_objects": 1, "poses": poses, "circles": circle,
                                   **_BALL_RECIPE})
        native.lib.add_objects(CHIPMUNK_API, at, ball, skin, SHAPE_FRICTION, SHAPE_ELASTICITY,
                               DENSITY, bodies + n_objects, made + n_parts)
    return bodies, made


# The ball's object_recipes fields that every ball shares (read only, so threads may share them).
_BALL_RECIPE = {"dynamic": native.ffi.new("int[]", [1]),
                "collision_types": native.ffi.new("uintptr_t[]", [0]),
                "part_end": native.ffi.new("int[]", [1]),
                "vertex_counts": native.ffi.new("int[]", [0])} if native.lib is not None else {}
if native.lib is not None:  # the types of the arrays every world makes, looked up once
    _ADDRESSES, _TRIPLE, _RECIPES = (native.ffi.typeof(t) for t in
                                     ("uintptr_t[]", "double[3]", "object_recipes *"))


def _free_compiled(space, lib, bodies, shapes, handles) -> None:
    """_free_space for a world native.c built (``handles`` stay alive until here, as there);
    ``lib``: native.c's, as it was when the world was built."""
    lib.free_world(CHIPMUNK_API, native.ffi.cast("void *", address(space)), shapes, len(shapes),
                   bodies, len(bodies))


class _MovingLayout:
    """The parts of a world's moving bodies as ``World._moving_shapes`` moves them: polygons
    grouped by vertex count (the bodies, D indices, and their local vertices, P×N×2), circles
    centred on their body (their bodies) and off it (their bodies and local centres, Q×1×2), and
    each frame's draw ranks, colours and vertex counts in the same order. A world's ball, the
    last moving body, is a centred circle whose radius comes with the world (``ball_slot``, its
    place among the circles, or None), so one layout serves every ball of a scene."""

    def __init__(self, bodies, ball: bool):
        polygons: dict[int, list] = {}
        centred, off_centre = [], []
        for d, rank, color, geom in bodies:
            if color == 0:  # the background colour: nothing to paint
                continue
            for part, local in zip(geom.parts, geom.local_points):
                if not isinstance(part, shapes.Circle):
                    polygons.setdefault(len(local), []).append((d, rank, color, local))
                elif part.centre == (0.0, 0.0):
                    centred.append((d, rank, color, part.radius))
                else:
                    off_centre.append((d, rank, color, part.radius, local))
        self.polygons = [(np.array([p[0] for p in group]), np.stack([p[3] for p in group]))
                         for group in polygons.values()]
        circles = centred + off_centre
        self.centred_circles = np.array([c[0] for c in centred], np.intp)
        self.off_centre_circles = np.array([c[0] for c in off_centre], np.intp)
        self.off_centre_points = np.stack([c[4] for c in off_centre]) if off_centre \
            else np.zeros((0, 1, 2))
        self.circle_radii = np.array([c[3] for c in circles], np.float64)
        self.ball_slot = len(centred) - 1 if ball else None
        # each group's and the circles' (rank, colour[, vertex count]) columns, for per_frame
        self._groups = [np.array([(p[1], p[2], len(p[3])) for p in group], np.intc).reshape(-1, 3)
                        for group in polygons.values()]
        self._circles = np.array([(c[1], c[2]) for c in circles], np.intc).reshape(-1, 2)

    def per_frame(self, frame_ids: np.ndarray) -> tuple:
        """(frame, rank, colour) of every shape of the frames ``frame_ids`` (the painter's frame
        index of each set of poses), polygons then circles, and the polygons' vertex counts, in
        the order ``_moving_shapes`` lays them out: each group frame by frame."""
        frames = len(frame_ids)
        tables = [(np.repeat(frame_ids, len(table)), np.tile(table, (frames, 1)))
                  for table in self._groups + [self._circles]]
        frame = np.concatenate([ids for ids, _ in tables]).astype(np.intc)
        rank = np.concatenate([table[:, 0] for _, table in tables])
        color = np.concatenate([table[:, 1] for _, table in tables])
        counts = np.concatenate([table[:, 2] for _, table in tables[:-1]] +
                                [np.zeros(0, np.intc)])
        return frame, rank, color, counts


class World:
    """A Chipmunk space holding one task plus an optional red ball.

    Built with raw Chipmunk calls in exactly the order pymunk's wrappers made them (a static body
    for the walls, then every object's body, its position and angle, its shapes and their materials),
    so the simulation is bit-identical to a pymunk-built one at a fraction of the cost; native.c's
    ``add_objects`` makes those calls from C, where it is built (a world's some 80 cffi calls cost
    as much as its first frame). ``bodies``
    are ``cpBody *``, task objects in order and then the ball. Every action gets a fresh space: one
    reused across actions would keep its spatial index's stamps and tree shape and its hash sets'
    orders from earlier actions, which reorder collision pairs and so change results.
    """

    def __init__(self, task: Task, ball: np.ndarray | None = None,
                 physics: Physics = SHIPPED_PHYSICS):
        self.task, self.scene, self.physics = task, compile_scene(task), physics
        space = chipmunk.cpSpaceNew()
        chipmunk.cpSpaceSetGravity(space, (0.0, GRAVITY))
        chipmunk.cpSpaceSetIterations(space, physics.iterations)
        chipmunk.cpSpaceSetSleepTimeThreshold(space, physics.sleep_time)
        chipmunk.cpSpaceSetIdleSpeedThreshold(space, physics.idle_speed)
        chipmunk.cpSpaceSetCollisionSlop(space, physics.collision_slop)
        if physics.collision_bias is not None:
            chipmunk.cpSpaceSetCollisionBias(space, physics.collision_bias)
        skin = physics.polygon_radius
        recipes = self.scene.recipes
        if ball is not None:
            recipes = recipes + [_ball_recipe(ball)]
        self.specs = [(obj, geom) for obj, geom, _, _ in recipes]
        if native.lib is not None:  # the walls, then the objects
            bodies, made = _add_objects_compiled(space, self.scene,
                                                 recipes[-1] if ball is not None else None, skin)
            self.bodies = [ffi.cast("cpBody *", body) for body in bodies[1:len(bodies)]]
            self._shapes, self._first_shape = made, len(WALL_VERTICES)
            free = functools.partial(_free_compiled, lib=native.lib, bodies=bodies, shapes=made)
        else:
            walls = chipmunk.cpBodyNewStatic()
            chipmunk.cpSpaceAddBody(space, walls)
            wall_shapes = []
            for vertices in WALL_VERTICES:
                shape = chipmunk.cpPolyShapeNew(walls, 4, vertices, IDENTITY, skin)
                _set_material(shape, 0, None)
                chipmunk.cpSpaceAddShape(space, shape)
                wall_shapes.append(shape)
            self.bodies, made = _add_objects(space, recipes, skin)
            self._shapes, self._first_shape = made, 0
            free = functools.partial(_free_space, bodies=[walls] + self.bodies,
                                     shapes=wall_shapes + made)
        # Draw ranks (indices into bodies) of the static and the moving objects, for render.
        self._static_ranks = [i for i, (obj, _) in enumerate(self.specs) if not obj.dynamic]
        self._dynamic_ranks = [i for i, (obj, _) in enumerate(self.specs) if obj.dynamic]
        self.dynamic = [self.bodies[i] for i in self._dynamic_ranks]
        if any(chipmunk.cpBodyGetMass(body) <= 0.0 for body in self.dynamic):
            raise ValueError(f"{task.task_id}: a dynamic body has no mass")
        # (body, kinetic energy below which Box2D's angular damping skips it): see damp_rotation.
        self._damped = [(body, chipmunk.cpBodyGetMass(body) * physics.idle_speed ** 2)
                        for body in self.dynamic]
        self._feature_rows = None  # features' rows before the first step, on first use
        self.touching = 0
        self.touch_events = GoalEvents()
        self.ball_ball = self.scene.ball_ball_goal
        handle = None
        if self.ball_ball:
            i, j = task.goal
            self._goal_bodies = (self.bodies[i], self.bodies[j])
            self._touch_distance = (self.specs[i][1].parts[0].radius + self.specs[j][1].parts[0].radius
                                    + BALL_TOUCH_THRESHOLD)
        else:
            handle = ffi.new_handle(self.touch_events)
            handler = chipmunk.cpSpaceAddCollisionHandler(space, GOAL_A, GOAL_B)
            handler.beginFunc, handler.separateFunc = _goal_contact_begins, _goal_contact_ends
            handler.userData = handle
        handles = [handle]
        if physics.bounce_threshold > 0:
            handles.append(ffi.new_handle(physics.bounce_threshold))
            handler = chipmunk.cpSpaceAddCollisionHandler(space, ANY_TYPE, ANY_TYPE)
            handler.beginFunc, handler.userData = _slow_impacts_do_not_bounce, handles[-1]
        self.space = ffi.gc(space, functools.partial(free, handles=handles))

    @property
    def body_shapes(self) -> list[list]:
        """Each object's Chipmunk shapes (cpShape *), in order."""
        out, start = [], self._first_shape  # (the walls' come first where native.c built them)
        for _, geom in self.specs:
            count = len(geom.parts)
            out.append([ffi.cast("cpShape *", self._shapes[k]) for k in range(start, start + count)])
            start += count
        return out

    def step(self) -> None:
        chipmunk.cpSpaceStep(self.space, DT)

    # --- state ------------------------------------------------------------------------------
    def pose(self, body) -> tuple[float, float, float]:
        """(x, y, angle) of a body as the world reports it. Chipmunk opens each step with the
        position update, so after a step bodies still stand where the step's old velocities put
        them; Box2D moves them with the new ones. Contacts are found on the same positions in both
        engines, but read-outs (frames, features, two-ball distances) lag one update behind Box2D's.
        With ``physics.read_ahead`` an awake body is reported where that next update will put it
        (less Chipmunk's bias velocity, which cffi cannot read)."""
        position, angle = chipmunk.cpBodyGetPosition(body), chipmunk.cpBodyGetAngle(body)
        if not self.physics.read_ahead or chipmunk.cpBodyIsSleeping(body):
            return position.x, position.y, angle
        v = chipmunk.cpBodyGetVelocity(body)
        return (position.x + v.x * DT, position.y + v.y * DT,
                angle + chipmunk.cpBodyGetAngularVelocity(body) * DT)

    def goal_holds(self) -> bool:
        if self.ball_ball:
            (ax, ay, _), (bx, by, _) = (self.pose(body) for body in self._goal_bodies)
            return math.hypot(ax - bx, ay - by) < self._touch_distance
        if self.touch_events:
            self.touching += sum(1 if event > 0 else -1 for event in self.touch_events)
            self.touch_events.clear()
        return self.touching > 0

    def run_blocks(self, early_stop: bool, max_steps: int, record=None,
                   stride: int = DEFAULT_STRIDE, poses: bool = False
                   ) -> tuple[Simulation, np.ndarray, np.ndarray]:
        """run_world's rule, a block of DAMPING_EVERY steps at a time, in compiled code
        (``native.c``): the block's first step and the frozen check after it, the rest of the
        block in a tight loop, then the damping. A contact goal is judged once per block, off the
        block's contact events (steps taken past the solving step change nothing); a two-ball goal
        after every step.

        ``poses`` (or ``record``) records the state after every step whose index is a multiple of
        ``stride`` (itself a multiple of DAMPING_EVERY, so those are blocks' first steps), with
        the number of recorded frames it stands for: more than one once everything is frozen,
        when the frames up to the last step are copies of it. → (the simulation, S×D×3 recorded
        ``pose``s of the D moving bodies, the S states' frame counts); ``record(copies)``, if
        given, is also called at each recorded state."""
        recording = poses or record is not None
        if recording and stride % DAMPING_EVERY:
            raise ValueError(f"stride must be a multiple of {DAMPING_EVERY}, not {stride}")
        if max_steps == 1:  # a one-frame context: setting up the loop costs more than its step
            self.step()  # the loop's first step; no goal is solved in one, nothing sleeps yet
            if record is not None:
                record(1)
            recorded = self.moving_poses()[None] if recording else np.empty((0, 0, 3))
            return Simulation(NOT_SOLVED, steps=1), recorded, np.ones(len(recorded), np.intc)
        loop = native.ffi
        run = native.Run(self._judge_for_compiled_loop, record)
        ctx = loop.new_handle(run)
        dynamic = loop.new("uintptr_t[]", [address(body) for body in self.dynamic])
        idle_energy = loop.new("double[]", [energy for _, energy in self._damped])
        goal = [address(body) for body in self._goal_bodies] if self.ball_ball \
            else [0, 0]
        # at most one state per stride, and the frozen one
        room = max_steps // stride + 2 if recording else 0
        recorded = np.empty((room, len(self.dynamic), 3))
        copies = np.empty(room, np.intc)
        state = loop.new("block_run *", {
            "space": loop.cast("void *", address(self.space)),
            "dynamic": loop.cast("void **", dynamic), "idle_energy": idle_energy,
            "n_dynamic": len(self.dynamic),
            "ball_ball": self.ball_ball, "goal_a": loop.cast("void *", goal[0]),
            "goal_b": loop.cast("void *", goal[1]),
            "touch_distance": self._touch_distance if self.ball_ball else 0.0,
            "read_ahead": self.physics.read_ahead, "pending_events": self.touch_events.pending,
            "touching": self.touching > 0, "early_stop": early_stop, "max_steps": max_steps,
            "stride": stride, "recording": recording, "dt": DT,
            "poses": loop.from_buffer("double[]", recorded),
            "pose_copies": loop.from_buffer("int[]", copies), "max_poses": room,
            "python_record": record is not None,
            "block_damping": BLOCK_DAMPING, "damping_every": DAMPING_EVERY,
            "steps_for_solution": STEPS_FOR_SOLUTION, "judge": native.JUDGE,
            "record": native.RECORD, "exact_hypot": native.EXACT_HYPOT, "ctx": ctx})
        steps = loop.new("int *")
        outcome = native.lib.run_blocks(CHIPMUNK_API, state, steps)
        if run.error is not None:
            raise run.error
        if outcome == -1:
            raise RuntimeError(f"more states recorded than the {room} there was room for")
        return Simulation(SOLVED if outcome == 1 else NOT_SOLVED, steps=steps[0]), \
            recorded[:state.n_poses], copies[:state.n_poses]

    def _judge_for_compiled_loop(self, steps: int, streak: int) -> tuple[int, int, bool]:
        """``_judge_contacts``, and whether the goal touches now (the compiled loop keeps that)."""
        streak, solved = self._judge_contacts(steps, streak)
        return streak, solved, self.touching > 0

    def _judge_contacts(self, steps: int, streak: int) -> tuple[int, int]:
        """The contact goal over the ``steps`` steps just taken → (the goal's streak after them,
        the offset of the step whose streak reached STEPS_FOR_SOLUTION, or -1)."""
        if self.touch_events:
            return self._replay_touch_events(steps, streak)
        if self.touching <= 0:  # the goal did not hold, or held, throughout
            return 0, -1
        streak += steps
        return streak, STEPS_FOR_SOLUTION - (streak - steps) - 1 if streak >= STEPS_FOR_SOLUTION else -1

    def _replay_touch_events(self, steps: int, streak: int) -> tuple[int, int]:
        """``_judge_contacts`` step by step, from the events of the ``steps`` steps just taken."""
        stamp = chipmunk.cpSpaceGetTimestamp(self.space) - steps
        pending = iter(self.touch_events)
        event = next(pending)
        solved = -1
        for offset in range(steps):
            stamp += 1  # Chipmunk's step counter, as the callbacks saw it during this step
            while event and abs(event) == stamp:
                self.touching += 1 if event > 0 else -1
                event = next(pending, 0)
            streak = streak + 1 if self.touching > 0 else 0
            if streak >= STEPS_FOR_SOLUTION:
                solved = offset
                break
        self.touch_events.clear()
        return streak, solved

    def frozen(self) -> bool:
        return all(map(chipmunk.cpBodyIsSleeping, self.dynamic))

    def damp_rotation(self, steps: int) -> None:
        """Box2D's angular damping, compounded over ``steps`` steps. Idle bodies are skipped: setting
        a velocity wakes a body, and a body below the idle speed is about to sleep."""
        factor = BLOCK_DAMPING if steps == DAMPING_EVERY else (1.0 + DT * ANGULAR_DAMPING) ** -steps
        sleeping, energy = chipmunk.cpBodyIsSleeping, chipmunk.cpBodyKineticEnergy
        get_spin, set_spin = chipmunk.cpBodyGetAngularVelocity, chipmunk.cpBodySetAngularVelocity
        for body, idle_energy in self._damped:
            if not sleeping(body) and energy(body) > idle_energy:
                set_spin(body, get_spin(body) * factor)

    def features(self) -> np.ndarray:
        """N×14 object states now (``feature_row``): the scene's objects, then the ball. Only
        the moving bodies' centre and angle change; the rest of every row is the world's first."""
        if self._feature_rows is None:
            rows = [self.scene.features]
            if len(self.specs) > len(self.scene.recipes):
                ball, geom = self.specs[-1]
                rows.append(feature_row(ball.shape, ball.color, (0.0, 0.0), 0.0, geom.diameter)[None])
            self._feature_rows = np.concatenate(rows)
        rows = self._feature_rows.copy()
        for rank, body in zip(self._dynamic_ranks, self.dynamic):
            centre = chipmunk.cpBodyGetCenterOfGravity(body)
            if self.physics.read_ahead:
                x, y, angle = self.pose(body)
                c, s = math.cos(angle), math.sin(angle)
                com = (x + c * centre.x - s * centre.y, y + s * centre.x + c * centre.y)
            else:
                at = chipmunk.cpBodyLocalToWorld(body, centre)
                com, angle = (at.x, at.y), chipmunk.cpBodyGetAngle(body)
            # feature_row's arithmetic, in Python floats, cast to float32 as it is stored
            row = rows[rank]
            row[0], row[1] = com[0] / SCENE_SIZE, com[1] / SCENE_SIZE
            row[2] = (angle % (2 * math.pi)) / (2 * math.pi)
        return rows

    def render(self, resolution: int = SCENE_SIZE) -> np.ndarray:
        """The frame at ``resolution`` px (a divisor of 256), exactly ``downsample`` of the 256-px one.
        Objects are drawn in order (later ones on top); the static ones come from a layer painted
        once per scene, the moving ones are painted into a copy of it at their draw ranks."""
        return self.render_poses(self.moving_poses()[None], resolution)[0]

    def moving_poses(self) -> np.ndarray:
        """D×3: the ``pose`` of each moving body now (the poses ``run_blocks`` records)."""
        return np.array([self.pose(body) for body in self.dynamic], np.float64).reshape(-1, 3)

    def render_poses(self, poses: np.ndarray, resolution: int = SCENE_SIZE,
                     out: np.ndarray | None = None) -> np.ndarray:
        """F frames of the moving bodies at F×D×3 poses (``moving_poses`` taken along a run),
        drawn together (F×R×R), into ``out`` when given."""
        return self.static_layer(resolution).draw_frames(self._moving_shapes(poses), len(poses),
                                                         out)

    def _moving_shapes(self, poses: np.ndarray, ball_radii=None,
                       frame_ids: np.ndarray | None = None) -> Shapes:
        """The painter's shapes of the moving bodies at F×D×3 poses, all frames at once: each
        part moved as ``shapes.world_parts`` moves it, with the same products (a stack of the
        same 2×2 matrix products gives the same bits), polygons grouped by vertex count. The order
        of a frame's shapes does not change what is painted: ranks decide, and the parts of one
        rank (one object) share its colour. ``ball_radii``: the ball's radius in each frame
        (default: this world's ball), for poses of several worlds of one scene; ``frame_ids``: the
        painter's frame of each (default 0 to F - 1)."""
        layout = self._moving_layout()
        frames = len(poses)
        angles = poses[:, :, 2].ravel().tolist()
        cos = np.array([math.cos(a) for a in angles]).reshape(poses.shape[:2])
        sin = np.array([math.sin(a) for a in angles]).reshape(poses.shape[:2])
        turns = np.empty(poses.shape[:2] + (2, 2))  # F×D shapes.rotation matrices
        turns[..., 0, 0], turns[..., 0, 1], turns[..., 1, 0], turns[..., 1, 1] = \
            cos, sin, np.negative(sin), cos
        at = poses[:, :, None, :2]  # F×D×1×2 positions
        points = [(np.matmul(local[None], turns[:, bodies]) + at[:, bodies]).reshape(-1, 2)
                  for bodies, local in layout.polygons]
        values = np.empty((frames, len(layout.circle_radii), 3))
        values[:, :, 2] = layout.circle_radii
        if layout.ball_slot is not None:
            values[:, layout.ball_slot, 2] = self.specs[-1][1].parts[0].radius \
                if ball_radii is None else ball_radii
        centred, off_centre = layout.centred_circles, layout.off_centre_circles
        values[:, :len(centred), :2] = poses[:, centred, :2]
        if len(off_centre):
            values[:, len(centred):, :2] = (np.matmul(layout.off_centre_points[None],
                                                      turns[:, off_centre]) + at[:, off_centre])[:, :, 0]
        return Shapes(*layout.per_frame(np.arange(frames) if frame_ids is None else frame_ids),
                      points=np.concatenate(points) if points else np.zeros((0, 2)),
                      circles=values.reshape(-1, 3))

    def _moving_layout(self) -> "_MovingLayout":
        """The moving bodies' parts, arranged for ``_moving_shapes``: kept per scene, with the ball
        and without it."""
        ball = len(self.specs) > len(self.scene.recipes)
        layout = self.scene.moving_layouts.get(ball)
        if layout is None:
            layout = self.scene.moving_layouts[ball] = _MovingLayout(
                [(d, rank, self.specs[rank][0].color, self.specs[rank][1])
                 for d, rank in enumerate(self._dynamic_ranks)], ball)
        return layout

    def static_layer(self, resolution: int) -> Canvas:
        """The scene's static objects painted at ``resolution``, kept for the STATIC_LAYERS
        scenes drawn last: a search draws task after task, and keeping every task's layers
        (190 KB at 256 px) would grow a simulator by ~0.5 GB over the task set."""
        key = (id(self.scene), resolution)
        with _STATIC_LOCK:
            entry = _STATIC_LAYERS.get(key)
            if entry is not None and entry[0] is self.scene:
                _STATIC_LAYERS.move_to_end(key)
                return entry[1]
        layer = Canvas(resolution)
        layer.draw_all(self._parts_of(self._static_ranks), self._static_ranks)
        with _STATIC_LOCK:  # the scene is held with its layer, so its id names no other scene
            _STATIC_LAYERS[key] = (self.scene, layer)
            while len(_STATIC_LAYERS) > STATIC_LAYERS:
                _STATIC_LAYERS.popitem(last=False)
        return layer

    def _parts_of(self, ranks, poses=None) -> list:
        """(world parts, colour) items of the objects at ``ranks``, where they stand now or at
        ``poses`` (one (x, y, angle) per rank): ``Canvas.draw_all``'s input."""
        items = []
        for k, rank in enumerate(ranks):
            body, (obj, geom) = self.bodies[rank], self.specs[rank]
            x, y, angle = self.pose(body) if poses is None else poses[k]
            items.append((shapes.world_parts(geom, (x, y), angle), obj.color))
        return items


def simulate(task: Task, action=None, *, stride: int = DEFAULT_STRIDE, frames: bool = False,
             features: bool = False, early_stop: bool = True, max_steps: int = MAX_STEPS,
             resolution: int = SCENE_SIZE, max_frames: int | None = None,
             skip_frames: int = 0, physics: Physics = SHIPPED_PHYSICS,
             frames_into: np.ndarray | None = None,
             paint_later: list | None = None) -> Simulation:
    """Simulate ``task`` with the tier-B ``action`` (None: no ball). Deterministic. Frames are
    ``resolution`` px square (see ``World.render``); ``skip_frames``: leave out the first ones, but
    never the last (see ``run_world``); ``max_frames``: draw only the first ones (the
    run still goes on to its status); ``frames_into``, ``paint_later``: see ``run_world``."""
    ball = None
    if action is not None:
        ball, reason = check_action(task, action)
        if ball is None:
            return Simulation(INVALID, reason=reason)
    return run_world(World(task, ball, physics), stride=stride, frames=frames, features=features,
                     early_stop=early_stop, max_steps=max_steps, resolution=resolution,
                     max_frames=max_frames, skip_frames=skip_frames, frames_into=frames_into,
                     paint_later=paint_later)


def simulate_batch(task: Task, actions, frames_into: np.ndarray, *,
                   features: Sequence[bool] | None = None, **options) -> list[Simulation]:
    """``simulate`` of each of K actions (``options``: its other arguments), action k's frames
    drawn into ``frames_into[k]`` (a C-contiguous K×T×R×R uint8 array; an invalid action's row
    is left as it is); ``features``: K flags, whose runs record their object states. With the
    compiled loop, every run's frames are painted together after the last run, in one painter
    call instead of one per action: its setup costs more than a few small shapes' pixels, and
    each frame is painted on its own, so the pixels are the same."""
    if frames_into.ndim != 4 or len(frames_into) != len(actions) \
            or frames_into.dtype != np.uint8 or not frames_into.flags.c_contiguous:
        raise ValueError(f"frames_into must be a C-contiguous {len(actions)}×T×R×R uint8 array, "
                         f"not {frames_into.dtype} {frames_into.shape}")
    pending: list | None = [] if native.lib is not None else None
    results, rows = [], []
    for k, action in enumerate(actions):
        drawn_later = len(pending) if pending is not None else 0
        results.append(simulate(task, action, features=bool(features is not None and features[k]),
                                frames_into=frames_into[k], paint_later=pending, **options))
        if pending is not None and len(pending) > drawn_later:
            rows.append(k)
    if pending:
        _paint_runs(pending, rows, options.get("resolution", SCENE_SIZE), frames_into)
    return results


def _paint_runs(pending: list, rows: list, resolution: int, out: np.ndarray) -> None:
    """The frames of runs of one scene, each with a ball ((world, poses, copies) as ``run_world``
    leaves them in ``paint_later``), painted in one pass into their rows of ``out``
    (K×T×R×R) and spread out there as ``_draw_into`` does."""
    world = pending[0][0]
    flat = out.reshape(-1, resolution, resolution)  # a view: ``out`` is C-contiguous
    distinct = [len(poses) for _, poses, _ in pending]
    frame_ids = np.concatenate([row * out.shape[1] + np.arange(count)
                                for row, count in zip(rows, distinct)])
    radii = np.repeat([ran.specs[-1][1].parts[0].radius for ran, _, _ in pending], distinct)
    shapes = world._moving_shapes(np.concatenate([poses for _, poses, _ in pending]), radii,
                                  frame_ids)
    world.static_layer(resolution).draw_frames_at(shapes, flat, frame_ids)
    for row, (_, _, copies_of) in zip(rows, pending):
        _spread(copies_of, out[row])


def run_world(world: World, *, stride: int = DEFAULT_STRIDE, frames: bool = False,
              features: bool = False, early_stop: bool = True, max_steps: int = MAX_STEPS,
              resolution: int = SCENE_SIZE, max_frames: int | None = None,
              skip_frames: int = 0, frames_into: np.ndarray | None = None,
              paint_later: list | None = None) -> Simulation:
    """The step loop: record every ``stride`` steps, stop when solved or (early_stop) frozen;
    at most ``max_frames`` frames are drawn. The first ``skip_frames`` of them are left out, and
    not drawn, but the last frame always stays: a run that stops early is padded with it (the
    oracle, which is given the context frames, needs only what comes after them).

    ``frames_into``: a T×R×R uint8 array (C-contiguous) that receives the frames after the
    skipped ones, the first T, padded with the last to T, drawn straight into it (the oracle's
    rollout array: no frame is copied on its way there); it is the result's ``frames``.
    ``paint_later``: with ``frames_into`` and the compiled loop, the frames are not drawn yet:
    (world, poses, copies) is appended to it for ``_paint_runs`` (``simulate_batch``)."""
    if frames_into is not None:
        frames = len(frames_into) > 0  # none wanted (τ′ = 0): the run gives its status only
        limit = skip_frames + len(frames_into)
        max_frames = limit if max_frames is None else min(max_frames, limit)
    room = max_steps if max_frames is None else max_frames  # frames still to draw
    if stride < 1:
        raise ValueError("stride must be >= 1")
    frame_list, feature_list = [], []
    if isinstance(world, World) and native.lib is not None and \
            (not (frames or features) or stride % DAMPING_EVERY == 0):
        # The moving bodies' poses are recorded in C and drawn together at the end: see
        # render_poses. Features are read in Python at each recorded state.
        result, poses, copies = world.run_blocks(
            early_stop, max_steps,
            (lambda copies: feature_list.extend([world.features()] * copies)) if features else None,
            stride, poses=frames)
        copies_of = []
        for copy_count in copies.tolist():  # at most ``room`` frames are drawn
            if room <= 0:
                break
            copies_of.append(min(copy_count, room))
            room -= copies_of[-1]
        poses = poses[:len(copies_of)]
        skip = min(skip_frames, sum(copies_of) - 1)
        while skip > 0:  # the poses of the skipped frames are not drawn
            left_out = min(skip, copies_of[0])
            skip -= left_out
            copies_of[0] -= left_out
            if not copies_of[0]:
                poses, copies_of = poses[1:], copies_of[1:]
        if frames_into is not None and frames and paint_later is not None:
            paint_later.append((world, poses, copies_of))
            drawn = frames_into
        elif frames_into is not None:
            drawn = _draw_into(world, poses, copies_of, resolution, frames_into) if frames \
                else frames_into
        else:
            drawn = np.repeat(world.render_poses(poses, resolution), copies_of, axis=0) \
                if frames else None
        return Simulation(result.status, drawn,
                          np.stack(feature_list).astype(np.float32) if features else None,
                          steps=result.steps)
    streak = 0
    status, last_step = NOT_SOLVED, max_steps - 1
    record = frames or features
    holds = world.goal_holds
    for step in range(max_steps):
        world.step()
        if record and step % stride == 0:
            if frames and len(frame_list) < room:
                frame_list.append(world.render(resolution))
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
            if frames and copies and len(frame_list) < room:
                frame_list += [world.render(resolution)] * min(copies, room - len(frame_list))
            if features and copies:
                feature_list += [world.features()] * copies
            break
    drawn = np.stack(frame_list[min(skip_frames, len(frame_list) - 1):]) if frames else None
    if frames_into is not None:
        if frames:
            frames_into[:] = drawn[np.minimum(np.arange(len(frames_into)), len(drawn) - 1)]
        drawn = frames_into
    return Simulation(status, drawn,
                      np.stack(feature_list).astype(np.float32) if features else None,
                      steps=step + 1)


def _draw_into(world: World, poses: list, copies_of: list, resolution: int,
               out: np.ndarray) -> np.ndarray:
    """The run's frames (pose i standing for copies_of[i] frames in a row) drawn into ``out``,
    padded with the last: each distinct pose painted once, at the front, then spread out."""
    world.render_poses(poses, resolution, out=out[:len(poses)])
    return _spread(copies_of, out)


def _spread(copies_of: list, out: np.ndarray) -> np.ndarray:
    """Frames painted once per distinct pose at the front of ``out`` moved out to their places,
    from the back (a pose's place is never before its own index), and padded with the last."""
    distinct = len(copies_of)
    start = sum(copies_of)
    for i in reversed(range(distinct)):
        start -= copies_of[i]
        if start != i or copies_of[i] > 1:
            out[start:start + copies_of[i]] = out[i]
    out[sum(copies_of):] = out[sum(copies_of) - 1]
    return out


def initial_frame(task: Task, action=None, resolution: int = SCENE_SIZE) -> np.ndarray:
    """The scene before any step (with the red ball if the action is valid), ``resolution`` px."""
    ball = None if action is None else check_action(task, action)[0]
    return World(task, ball).render(resolution)


@ffi.callback("void(cpShape *, cpContactPointSet *, void *)")
def _query_hit(shape, contacts, hits):
    depth = min(contacts.points[k].distance for k in range(contacts.count))
    ffi.from_handle(hits).append((int(ffi.cast("uintptr_t", shape)), depth))


def initial_overlaps(task: Task, tolerance: float = 0.5) -> list[tuple[int, int]]:
    """Pairs of scene objects (at least one dynamic) that overlap by more than ``tolerance`` px."""
    world = World(task)
    owner = {int(ffi.cast("uintptr_t", shape)): i
             for i, own in enumerate(world.body_shapes) for shape in own}
    pairs = set()
    for i, (own, (obj, _)) in enumerate(zip(world.body_shapes, world.specs)):
        if not obj.dynamic:
            continue
        for shape in own:
            hits = []
            # Chipmunk's own query (not every pair): it tests only shapes whose index boxes meet.
            chipmunk.cpSpaceShapeQuery(world.space, shape, _query_hit, ffi.new_handle(hits))
            for address, depth in hits:
                j = owner.get(address)
                if j is not None and j != i and depth < -tolerance:
                    pairs.add((min(i, j), max(i, j)))
    return sorted(pairs)
