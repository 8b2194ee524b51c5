"""PHYRE's Python API on this benchmark, for code written against ``import phyre`` (issue 18).

PHYRE's own wheels stop at Python 3.9. This module gives the calls its tutorials and agents use, with
PHYRE's names, signatures, dtypes and conventions (``../shared/reference/phyre-python-api.md``),
on this project's tasks and engine::

    import phyre_ros.phyre_api as phyre
    train, dev, test = phyre.get_fold("ball_within_template", 0)
    simulator = phyre.initialize_simulator(test, "ball")
    evaluator = phyre.Evaluator(test)
    ...

What differs from PHYRE (docs/phyre_api.md says more):
- the engine is pymunk, not Box2D, and the tasks are this project's task set (``phyre-ros
  --task-set``, or ``PHYRE_ROS_TASK_SET``), re-created and re-selected, not PHYRE's instances;
- only the ``ball`` tier exists, so only its two setups (``ball_cross_template``,
  ``ball_within_template``), with folds 0–9;
- the action cache (``simulation_cache.get_default_100k_cache``) holds the first 1,000 of PHYRE's
  100,000 cached actions, with their statuses on this engine, not 100,000.
"""
from __future__ import annotations

import enum
import types
from collections import Counter

import numpy as np

from phyre_bench import actions as act
from phyre_bench import folds as _folds
from phyre_bench.cache import ActionCache
from phyre_bench.constants import COLOR_RGB, DEFAULT_STRIDE, SCENE_SIZE
from phyre_bench.taskset import load_tasks
from phyre_bench.world import World, check_action, initial_frame, simulate

ACTION_TIERS = ("ball",)
MAIN_EVAL_SETUPS = ("ball_cross_template", "ball_within_template")
MAX_TEST_ATTEMPTS = 100
NUM_COLORS = 7
SCENE_WIDTH = SCENE_HEIGHT = SCENE_SIZE
AUCCESS_METRIC = "independent_solved_by_aucs"
SHAPES = ("BALL", "BAR", "JAR", "STANDINGSTICKS")  # feature columns 4–7
COLORS = ("RED", "GREEN", "BLUE", "PURPLE", "GRAY", "BLACK")  # feature columns 8–13


class SimulationStatus(enum.IntEnum):
    """> 0 solved, < 0 a valid attempt that failed, 0 invalid (PHYRE's sign convention)."""

    NOT_SOLVED = -1
    INVALID_INPUT = 0
    SOLVED = 1
    UNSTABLY_SOLVED = 2
    STABLY_SOLVED = 3

    def is_solved(self) -> bool:
        return self in (SimulationStatus.SOLVED, SimulationStatus.UNSTABLY_SOLVED,
                        SimulationStatus.STABLY_SOLVED)

    def is_stably_solved(self) -> bool:
        return self is SimulationStatus.STABLY_SOLVED

    def is_not_solved(self) -> bool:
        return self is SimulationStatus.NOT_SOLVED

    def is_invalid(self) -> bool:
        return self is SimulationStatus.INVALID_INPUT


# --- setups and folds ---------------------------------------------------------------------------

def list_eval_setups() -> tuple[str, ...]:
    return tuple(sorted(MAIN_EVAL_SETUPS))


def eval_setup_to_action_tier(eval_setup_name: str) -> str:
    for tier in ACTION_TIERS:
        if eval_setup_name.startswith(tier):
            return tier
    raise ValueError(f"{eval_setup_name!r} names no action tier; tiers here: "
                     f"{', '.join(ACTION_TIERS)}")


def get_fold(eval_setup: str, seed: int) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """(train, dev, test) task ids of fold ``seed`` (0–9), each sorted; train + dev is the whole
    training pool, as in PHYRE."""
    if eval_setup not in MAIN_EVAL_SETUPS:
        raise ValueError(f"unknown eval setup {eval_setup!r}; known: {', '.join(list_eval_setups())}")
    fold = _folds.get_fold(eval_setup, seed, load_tasks())
    return tuple(sorted(fold.train)), tuple(sorted(fold.dev)), tuple(sorted(fold.test))


# --- simulation ---------------------------------------------------------------------------------

class FeaturizedObjects:
    """T×N×14 object features (``World.features``): PHYRE's columns, the user's ball last."""

    def __init__(self, featurized_objects: np.ndarray):
        assert featurized_objects.ndim == 3 and featurized_objects.shape[-1] == 14, \
            f"featurized objects are T×N×14, not {featurized_objects.shape}"
        self.features = featurized_objects

    xs = property(lambda self: self.features[:, :, 0])
    ys = property(lambda self: self.features[:, :, 1])
    angles = property(lambda self: self.features[:, :, 2])
    states = property(lambda self: self.features[:, :, :3])
    diameters = property(lambda self: self.features[0, :, 3])
    shapes_one_hot = property(lambda self: self.features[0, :, 4:8])
    colors_one_hot = property(lambda self: self.features[0, :, 8:14])
    shapes = property(lambda self: [SHAPES[i] for i in self.shapes_one_hot.argmax(axis=1)])
    colors = property(lambda self: [COLORS[i] for i in self.colors_one_hot.argmax(axis=1)])
    num_objects = property(lambda self: self.features.shape[1])
    num_user_inputs = property(lambda self: sum(c == "RED" for c in self.colors))
    num_scene_objects = property(lambda self: self.num_objects - self.num_user_inputs)


class Simulation:
    def __init__(self, *, status=None, images=None, featurized_objects=None):
        self.status = status
        self.images = images
        self.featurized_objects = None if featurized_objects is None else \
            FeaturizedObjects(featurized_objects)


class ActionSimulator:
    """Simulates ball-tier actions on a list of tasks; a ``task_index`` is a position in
    ``task_ids``."""

    def __init__(self, tasks, action_mapper, no_goals: bool = True):
        tasks = list(tasks.values()) if isinstance(tasks, dict) else list(tasks)
        if isinstance(action_mapper, str) and action_mapper not in ACTION_TIERS:
            raise KeyError(f"action tier {action_mapper!r}: only {', '.join(ACTION_TIERS)} "
                           f"exists on this benchmark")
        if not no_goals:
            raise NotImplementedError("goal encodings (no_goals=False) are not offered: every "
                                      "tier-B goal is 'green touches blue or purple'")
        self._tasks = tasks
        self.tier = action_mapper if isinstance(action_mapper, str) else "unknown"

    task_ids = property(lambda self: tuple(t.task_id for t in self._tasks))
    action_space_dim = property(lambda self: 3)
    goals = property(lambda self: None)  # PHYRE's default (no_goals=True)

    @property
    def initial_scenes(self) -> np.ndarray:
        """num_tasks × 256 × 256 colour codes, int64 as PHYRE's (its images are uint8)."""
        return np.stack([initial_frame(t) for t in self._tasks]).astype(np.int64)

    @property
    def initial_featurized_objects(self) -> list[FeaturizedObjects]:
        return [FeaturizedObjects(World(t).features()[None]) for t in self._tasks]

    def sample(self, valid_only: bool = True, rng: np.random.RandomState | None = None
               ) -> np.ndarray:
        """A uniform action in [0, 1)³; with ``valid_only``, drawn again until its ball fits in the
        scene (occlusion is not checked, as in PHYRE)."""
        rng = rng or np.random.RandomState()
        while True:
            action = rng.uniform(size=3)
            if not valid_only or act.mapping_reasons(action)[0] == "":
                return action

    def build_discrete_action_space(self, max_actions: int, seed: int = 1) -> list[np.ndarray]:
        """PHYRE's action generator with ``seed`` (the action cache's, seed 42)."""
        return list(act.action_space(max_actions, seed).astype(np.float64))

    def simulate_action(self, task_index: int, action, *, need_images: bool = True,
                        need_featurized_objects: bool = False, stride: int = DEFAULT_STRIDE,
                        stable: bool = False) -> Simulation:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (3,):
            if np.all((action >= 0) & (action <= 1)):
                raise TypeError(f"a ball-tier action has 3 components, not {action.size}")
            return Simulation(status=SimulationStatus.INVALID_INPUT)
        task = self._tasks[task_index]
        if check_action(task, action)[0] is None:  # off range, outside the scene or occluding
            return Simulation(status=SimulationStatus.INVALID_INPUT)
        record = stride > 0
        run = simulate(task, action, stride=stride if record else DEFAULT_STRIDE,
                       frames=need_images and record, features=need_featurized_objects and record)
        status = SimulationStatus(int(run.status))
        if stable and status.is_solved():
            from phyre_bench.selection import is_stable
            status = SimulationStatus.STABLY_SOLVED if is_stable(task, action) else \
                SimulationStatus.UNSTABLY_SOLVED
        images = run.frames if record else np.zeros((0, SCENE_SIZE, SCENE_SIZE), np.uint8)
        objects = run.features if record else None
        return Simulation(status=status, images=images if need_images else None,
                          featurized_objects=objects if need_featurized_objects else None)

    def simulate_single(self, task_index: int, action, need_images: bool = True,
                        stride: int = DEFAULT_STRIDE, stable: bool = False):
        """Deprecated in PHYRE 0.2: (status, images or None)."""
        run = self.simulate_action(task_index, action, need_images=need_images, stride=stride,
                                   stable=stable)
        return run.status, run.images


def initialize_simulator(task_ids, action_tier: str) -> ActionSimulator:
    tasks = load_tasks()
    missing = [t for t in task_ids if t not in tasks]
    if missing:
        raise RuntimeError(f"unknown task ids: {', '.join(missing[:10])}"
                           f"{' …' if len(missing) > 10 else ''}")
    return ActionSimulator([tasks[t] for t in task_ids], action_tier)


# --- evaluation ---------------------------------------------------------------------------------

def _weights() -> np.ndarray:
    k = np.arange(1, MAX_TEST_ATTEMPTS + 1)
    return np.log(k + 1) - np.log(k)


def compute_metrics(raw_simulation_log) -> dict:
    """PHYRE's raw metrics of a log of (task id, status) pairs; invalid attempts are dropped."""
    assert isinstance(raw_simulation_log, (list, tuple)), "the log is a list of (task, status)"
    log = [(task, SimulationStatus(int(status))) for task, status in raw_simulation_log
           if not SimulationStatus(int(status)).is_invalid()]
    attempts, solved_at, first_points = Counter(), {}, []
    for position, (task, status) in enumerate(log, 1):
        attempts[task] += 1
        if status.is_solved() and task not in solved_at:
            solved_at[task] = attempts[task]
            first_points.append(position)
    solved_by = [0] * (MAX_TEST_ATTEMPTS + 1)
    for k in range(1, MAX_TEST_ATTEMPTS + 1):
        solved_by[k] = sum(1 for at in solved_at.values() if at <= k)
    weights = _weights()
    aucs = [0.0] + [float(np.dot(weights[:k], solved_by[1:k + 1]) / weights[:k].sum())
                    for k in range(1, MAX_TEST_ATTEMPTS + 1)]
    return {"independent_solved_by": solved_by, AUCCESS_METRIC: aucs,
            "global_solved_by": {n: sum(1 for p in first_points if p <= n)
                                 for n in (100, 1000, 100000)},
            "total_attempts": len(log), "total_solved": len(solved_at)}


class Evaluator:
    """Logs attempts per task (at most MAX_TEST_ATTEMPTS valid ones) and computes AUCCESS."""

    def __init__(self, task_ids):
        self.task_ids = task_ids
        self._log: list[tuple[str, SimulationStatus]] = []
        self.attempts_per_task_index = [0] * len(task_ids)

    def maybe_log_attempt(self, task_index: int, status) -> bool:
        status = SimulationStatus(int(status))
        if status.is_invalid():
            return False
        assert self.attempts_per_task_index[task_index] < MAX_TEST_ATTEMPTS, \
            f"task {task_index} already has {MAX_TEST_ATTEMPTS} attempts"
        self._log.append((self.task_ids[task_index], status))
        self.attempts_per_task_index[task_index] += 1
        return True

    def get_attempts_for_task(self, task_index: int) -> int:
        return self.attempts_per_task_index[task_index]

    def __len__(self) -> int:
        return len(self._log)

    def compute_all_metrics(self) -> dict:
        """``compute_metrics`` of the log, every value divided by the number of tasks."""
        n = len(self.task_ids)

        def scaled(value):
            if isinstance(value, dict):
                return {k: scaled(v) for k, v in value.items()}
            if isinstance(value, list):
                return [v / n for v in value]
            return value / n
        return scaled(compute_metrics(self._log))

    def get_auccess(self, attempts: int = MAX_TEST_ATTEMPTS) -> float:
        return self.compute_all_metrics()[AUCCESS_METRIC][attempts]

    get_aucess = get_auccess  # PHYRE's older spelling, which its notebooks use


# --- the action cache ---------------------------------------------------------------------------

class SimulationCache:
    """The task set's action cache in PHYRE's shape: PHYRE's first 1,000 cached actions (seed 42)
    and each task's statuses on this engine."""

    def __init__(self, cache: ActionCache):
        self._cache = cache
        self.action_array = cache.actions.astype(np.float32)

    def __len__(self) -> int:
        return len(self.action_array)

    @property
    def task_ids(self) -> frozenset:
        return frozenset(self._cache.task_ids)

    def load_simulation_states(self, task_id: str) -> np.ndarray:
        return np.asarray(self._cache.statuses_for(task_id), np.int8)

    def get_sample(self, task_ids=None, num_actions: int | None = None) -> dict:
        task_ids = self.task_ids if task_ids is None else task_ids
        num_actions = len(self) if num_actions is None else num_actions
        if num_actions > len(self):
            raise ValueError(f"{num_actions} actions asked for; the cache holds {len(self)}")
        return {"task_ids": task_ids, "actions": self.action_array[:num_actions],
                "simulation_statuses": np.stack([self.load_simulation_states(t)[:num_actions]
                                                 for t in task_ids])}


def get_default_100k_cache(tier: str) -> SimulationCache:
    """PHYRE's name for its 100,000-action cache; here the task set's 1,000-action one."""
    if tier not in ACTION_TIERS:
        raise ValueError(f"no action cache for tier {tier!r}; tiers here: {', '.join(ACTION_TIERS)}")
    return SimulationCache(ActionCache.load())


# --- pictures -----------------------------------------------------------------------------------

SOLVED_STRIP = (11, 102, 35)
NOT_SOLVED_STRIP = (121, 6, 4)


def observations_to_uint8_rgb(scene: np.ndarray, user_input=(), is_solved=None) -> np.ndarray:
    """Colour codes → H×W×3 uint8 in PHYRE's palette, flipped so row 0 is the top; ``user_input``
    points (x, y) painted red; with ``is_solved``, a 5-px strip on top (green or dark red)."""
    palette = np.array(COLOR_RGB, np.uint8)
    rgb = palette[np.asarray(scene)]
    for x, y in user_input:
        if 0 <= x < rgb.shape[1] and 0 <= y < rgb.shape[0]:
            rgb[int(y), int(x)] = (255, 0, 0)
    rgb = rgb[::-1]
    if is_solved is not None:
        strip = np.full((5, rgb.shape[1], 3), 255, np.uint8)
        strip[:, 5:-5] = SOLVED_STRIP if is_solved else NOT_SOLVED_STRIP
        rgb = np.concatenate([strip, rgb])
    return np.ascontiguousarray(rgb)


def observations_to_float_rgb(scene: np.ndarray, user_input=(), is_solved=None) -> np.ndarray:
    return observations_to_uint8_rgb(scene, user_input, is_solved) / 255.0


# PHYRE's submodules that user code reads names from (phyre.simulation_cache.INVALID, phyre.vis…).
simulation_cache = types.SimpleNamespace(SOLVED=1, NOT_SOLVED=-1, INVALID=0, ACTION_SEED=42,
                                         SimulationCache=SimulationCache,
                                         get_default_100k_cache=get_default_100k_cache)
vis = types.SimpleNamespace(observations_to_uint8_rgb=observations_to_uint8_rgb,
                            observations_to_float_rgb=observations_to_float_rgb)
metrics = types.SimpleNamespace(MAX_TEST_ATTEMPTS=MAX_TEST_ATTEMPTS, AUCCESS_METRIC=AUCCESS_METRIC,
                                TRAIN_SHARE=_folds.TRAIN_SHARE, Evaluator=Evaluator,
                                compute_metrics=compute_metrics, get_fold=get_fold)
__all__ = ["ACTION_TIERS", "MAIN_EVAL_SETUPS", "MAX_TEST_ATTEMPTS", "ActionSimulator", "Evaluator",
           "FeaturizedObjects", "Simulation", "SimulationStatus", "compute_metrics",
           "eval_setup_to_action_tier", "get_default_100k_cache", "get_fold",
           "initialize_simulator", "list_eval_setups", "observations_to_float_rgb",
           "observations_to_uint8_rgb", "simulation_cache"]
