"""Scene description and the task-authoring API used by the 25 templates.

A template is a function ``build(C, **params)`` that places objects with ``C.add(...)`` and names the
goal with ``C.set_goal(a, b)``. Placement keywords (left, right, top, bottom, center_x, center_y) refer
to the object's axis-aligned bounding box in pixels and are applied in PHYRE's fixed order after the
angle (degrees), so a later keyword overrides an earlier one on the same axis (spec §2).
"""
from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import asdict, dataclass, field
from typing import Callable

from . import shapes
from .constants import BLACK, BLUE, COLOR_NAMES, GRAY, GREEN, PURPLE, SCENE_SIZE

PLACEMENT_ORDER = ("left", "right", "top", "bottom", "center_x", "center_y")


class Skip(Exception):
    """Raised by a template for a parameter combination that gives no valid task."""


@dataclass
class ObjectSpec:
    """One scene body. ``x, y`` is the body origin in px, ``angle`` in radians (CCW, y up)."""

    shape: str
    scale: float
    dynamic: bool
    x: float = 0.0
    y: float = 0.0
    angle: float = 0.0
    color: int = 0

    @property
    def geometry(self) -> shapes.ShapeGeometry:
        return shapes.GEOMETRY[self.shape](self.scale)

    def _bounds(self):
        left, right, bottom, top = shapes.local_bounds(self.geometry, self.angle)
        return left + self.x, right + self.x, bottom + self.y, top + self.y

    @property
    def left(self) -> float:
        return self._bounds()[0]

    @property
    def right(self) -> float:
        return self._bounds()[1]

    @property
    def bottom(self) -> float:
        return self._bounds()[2]

    @property
    def top(self) -> float:
        return self._bounds()[3]

    @property
    def width(self) -> float:
        b = self._bounds()
        return b[1] - b[0]

    @property
    def height(self) -> float:
        b = self._bounds()
        return b[3] - b[2]

    @property
    def center_x(self) -> float:
        b = self._bounds()
        return (b[0] + b[1]) / 2

    @property
    def center_y(self) -> float:
        b = self._bounds()
        return (b[2] + b[3]) / 2

    def set(self, angle: float | None = None, **placement) -> "ObjectSpec":
        unknown = set(placement) - set(PLACEMENT_ORDER)
        if unknown:
            raise TypeError(f"unknown placement keywords {sorted(unknown)}")
        if angle is not None:
            self.angle = math.radians(angle)
        for key in PLACEMENT_ORDER:
            if key not in placement:
                continue
            value = float(placement[key])
            if key in ("left", "right", "center_x"):
                self.x = float(self.x + value - getattr(self, key))
            else:
                self.y = float(self.y + value - getattr(self, key))
        return self


@dataclass(eq=False)
class Task:
    """A task: scene bodies (walls excluded) and the goal "body goal[0] touches body goal[1]"."""

    task_id: str
    objects: list[ObjectSpec]
    goal: tuple[int, int]
    params: dict = field(default_factory=dict)

    @property
    def template_id(self) -> str:
        return self.task_id.split(":")[0]

    @property
    def description(self) -> str:
        a, b = (self.objects[i] for i in self.goal)
        return (f"make the {COLOR_NAMES[a.color]} {a.shape} touch the "
                f"{COLOR_NAMES[b.color]} {b.shape}")

    def to_dict(self) -> dict:
        return {"id": self.task_id, "goal": list(self.goal), "params": self.params,
                "objects": [asdict(o) for o in self.objects]}

    @classmethod
    def from_dict(cls, data: dict) -> "Task":
        return cls(data["id"], [ObjectSpec(**o) for o in data["objects"]], tuple(data["goal"]),
                   data.get("params", {}))


class TaskBuilder:
    """What a template's build function receives as ``C``."""

    width = height = SCENE_SIZE

    def __init__(self):
        self.objects: list[ObjectSpec] = []
        self.goal: tuple[int, int] | None = None

    def add(self, kind: str, scale: float, angle: float | None = None, **placement) -> ObjectSpec:
        """``kind`` is 'dynamic ball', 'static bar', 'dynamic jar', ... ; angle in degrees."""
        motion, shape = kind.split()
        if motion not in ("dynamic", "static") or shape not in shapes.GEOMETRY:
            raise ValueError(f"unknown object kind {kind!r}")
        obj = ObjectSpec(shape=shape, scale=float(scale), dynamic=motion == "dynamic",
                         color=GRAY if motion == "dynamic" else BLACK)
        obj.set(angle=angle, **placement)
        self.objects.append(obj)
        return obj

    def set_goal(self, first: ObjectSpec, second: ObjectSpec) -> None:
        """Goal: ``first`` (dynamic, turns green) touches ``second`` (blue if dynamic, else purple)."""
        if not first.dynamic:
            raise ValueError("the first goal object must be dynamic")
        self.goal = (self._index(first), self._index(second))
        first.color = GREEN
        second.color = BLUE if second.dynamic else PURPLE

    def _index(self, obj: ObjectSpec) -> int:
        for i, o in enumerate(self.objects):
            if o is obj:
                return i
        raise ValueError("object was not added to this task")


@dataclass(frozen=True)
class SearchParams:
    """How candidates of a template are filtered (spec §4.1 steps 4–7)."""

    exclude_trivial: bool = False
    diversify: bool = False
    # PHYRE requires BALL:GOOD_STABLE almost everywhere; False keeps candidates with 3 plain solves.
    require_stable: bool = True
    max_search: int = 200  # PHYRE's max_search_tasks
    budget: int = 2000  # valid random actions at most per candidate (PHYRE: >= 10,000)
    give_up: int = 0  # reject after this many valid actions without a single solve (0: budget / 2)
    # False: PHYRE's script declares no search settings (00001, 00020 in PHYRE): no solvability is
    # asked for, and the first 100 candidates of the window are the template's tasks.
    required: bool = True


@dataclass(frozen=True)
class Conventions:
    """How a task set turns a template's grids into candidates, and which candidates it skips
    besides those its build function skips. The ``spec`` set's differ from PHYRE's
    (docs/template_fidelity.md, "Global differences" 1 and 2); the ``phyre`` set, being rebuilt
    to PHYRE's facts (issue 14), follows PHYRE's."""

    # PHYRE's order: the product over the parameter names sorted alphabetically, its indices
    # sorted by the md5 of the bare index (str(i)). Otherwise the spec set's: the names in
    # declaration order, the indices sorted by the md5 of "TTTTT:i".
    phyre_order: bool
    skip_outside: bool  # skip a candidate with a dynamic body outside the scene (PHYRE does not)
    skip_overlaps: bool  # reject one whose bodies overlap at the start (PHYRE does not)
    # PHYRE's search window: selection looks at exactly the first max_search buildable candidates,
    # and the diversity filter at every one of them that passes. Otherwise the spec set's: up to
    # three times the window, and the diversity filter at the first 150 that pass.
    phyre_window: bool


CONVENTIONS = {"spec": Conventions(phyre_order=False, skip_outside=True, skip_overlaps=True,
                                   phyre_window=False),
               "phyre": Conventions(phyre_order=True, skip_outside=False, skip_overlaps=False,
                                    phyre_window=True)}


@dataclass(frozen=True)
class Template:
    template_id: str
    build: Callable
    grids: dict
    search: SearchParams
    conventions: Conventions = CONVENTIONS["spec"]

    def candidates(self) -> list[dict]:
        """The Cartesian product of the parameter grids in the task set's shuffled order."""
        names = sorted(self.grids) if self.conventions.phyre_order else list(self.grids)
        combos = [dict(zip(names, values))
                  for values in itertools.product(*(self.grids[n] for n in names))]
        salt = "" if self.conventions.phyre_order else f"{self.template_id}:"
        order = sorted(range(len(combos)),
                       key=lambda i: hashlib.md5(f"{salt}{i}".encode()).hexdigest())
        return [combos[i] for i in order]

    def make(self, params: dict, task_id: str = "") -> Task:
        """Build one task from a parameter combination; raises Skip for invalid combinations."""
        builder = TaskBuilder()
        self.build(builder, **params)
        if builder.goal is None:
            raise ValueError(f"template {self.template_id} set no goal")
        clean = {k: (float(v) if isinstance(v, float) or hasattr(v, "dtype") else v)
                 for k, v in params.items()}
        task = Task(task_id or f"{self.template_id}:???", builder.objects, builder.goal, clean)
        if self.conventions.skip_outside:
            for obj in task.objects:
                if obj.dynamic and (obj.left < 0 or obj.right > SCENE_SIZE
                                    or obj.bottom < 0 or obj.top > SCENE_SIZE):
                    raise Skip("a dynamic object is outside the scene")
        return task


# Every task set's templates by id: "spec" (phyre_bench.templates_spec, written from the spec's
# descriptions) and "phyre" (phyre_bench.templates_phyre, PHYRE's task scripts' facts).
TEMPLATE_SETS: dict[str, dict[str, Template]] = {name: {} for name in CONVENTIONS}


def template(template_id: str, search: SearchParams = SearchParams(), task_set: str = "spec",
             **grids):
    """Register ``build`` as template ``template_id`` of ``task_set`` with the given parameter
    grids, under that set's conventions."""

    def register(build):
        TEMPLATE_SETS[task_set][template_id] = Template(
            template_id, build, {k: list(v) for k, v in grids.items()}, search,
            CONVENTIONS[task_set])
        return build

    return register
