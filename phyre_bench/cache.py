"""The action cache (spec §5): one fixed action list and, per task, the status of each action.

Actions: ``np.random.RandomState(42)``, uniform in the unit cube, keeping only actions whose ball fits
inside the scene (occlusion is per task and shows up as INVALID). The list for N actions is a prefix of
the list for any larger N, so a cache is extended without recomputing what it has.

Building is parallel over tasks and resumable: each task's statuses are kept in a work directory as
they finish, and a rebuild only simulates what is missing.
"""
from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import actions as act
from .batch import worker_signals
from .constants import INVALID, SHIPPED_CACHE
from .taskset import load_tasks
from .world import simulate, valid_mask

ACTION_SEED = 42
DEFAULT_ACTIONS = 1000
WORK_DIR = Path(".cache") / "action_cache"


def cache_actions(n: int) -> np.ndarray:
    """The first ``n`` cached actions, float32 n×3."""
    return act.action_space(n, ACTION_SEED)


def task_digest(task) -> str:
    """A short hash of a task's content: cached statuses belong to exactly this scene."""
    return hashlib.sha1(json.dumps(task.to_dict(), sort_keys=True).encode()).hexdigest()[:12]


@dataclass
class ActionCache:
    actions: np.ndarray  # N×3 float32
    task_ids: list[str]
    statuses: np.ndarray  # T×N int8: 1 SOLVED, -1 NOT_SOLVED, 0 INVALID
    digests: list[str]  # task_digest of each task when its statuses were computed

    def __post_init__(self):
        self._row = {t: i for i, t in enumerate(self.task_ids)}

    @property
    def num_actions(self) -> int:
        return len(self.actions)

    def statuses_for(self, task_id: str) -> np.ndarray:
        try:
            return self.statuses[self._row[task_id]]
        except KeyError:
            raise KeyError(f"task {task_id} is not in the action cache") from None

    def save(self, path: Path | str) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez_compressed(tmp, actions=self.actions, task_ids=np.array(self.task_ids),
                            statuses=self.statuses, digests=np.array(self.digests))
        tmp.replace(path)  # readers never see a half-written cache

    @classmethod
    def load(cls, path: Path | str = SHIPPED_CACHE) -> "ActionCache":
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no action cache at {path}; build it with "
                                    f"`phyre-ros cache build --out {path}`")
        try:
            with np.load(path) as data:
                return cls(data["actions"], [str(t) for t in data["task_ids"]],
                           data["statuses"].astype(np.int8), [str(d) for d in data["digests"]])
        except (ValueError, OSError, KeyError, AttributeError, EOFError, zipfile.BadZipFile):
            # np.load reads anything: a pickle it refuses, a zip without our arrays, a text file
            raise ValueError(f"{path} is not an action cache (`phyre-ros cache build` writes "
                             f"them)") from None


def task_statuses(task, actions: np.ndarray) -> np.ndarray:
    """Statuses of all actions on one task (INVALID without simulating)."""
    out = np.full(len(actions), INVALID, dtype=np.int8)
    valid = valid_mask(task, actions)
    for i in np.flatnonzero(valid):
        out[i] = simulate(task, actions[i]).status
    return out


def _work_file(work_dir: Path, task) -> Path:
    # Keyed by the task's content too, so a re-generated task never reuses stale statuses.
    return work_dir / f"{task.task_id.replace(':', '_')}_{task_digest(task)}.npy"


def _seed_work_files(cache: ActionCache, task_ids, work_dir: Path) -> None:
    """Start from an existing cache's statuses where its tasks are unchanged (extending 1k → 10k)."""
    tasks = load_tasks()
    for task_id in task_ids:
        if task_id not in cache.task_ids:
            continue
        task = tasks[task_id]
        row = cache.task_ids.index(task_id)
        path = _work_file(work_dir, task)
        have = len(np.load(path)) if path.exists() else 0
        if cache.digests[row] == task_digest(task) and cache.num_actions > have:
            np.save(path, cache.statuses[row])


def _build_one(job) -> tuple[str, np.ndarray]:
    task_id, n, work_dir = job
    task = load_tasks()[task_id]
    path = _work_file(work_dir, task)
    have = np.load(path) if path.exists() else np.zeros(0, np.int8)
    if len(have) < n:
        actions = cache_actions(n)
        extra = task_statuses(task, actions[len(have):])
        have = np.concatenate([have, extra])
        tmp = path.with_suffix(".tmp.npy")
        np.save(tmp, have)
        tmp.replace(path)  # atomic: an interrupt never leaves a half-written file
    return task_id, have[:n]


class _InProcess:
    """A one-worker stand-in for multiprocessing.Pool (no fork; easy to debug and profile)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    @staticmethod
    def imap_unordered(func, jobs):
        return map(func, jobs)


def build_cache(task_ids: list[str], n_actions: int = DEFAULT_ACTIONS, workers: int | None = None,
                work_dir: Path = WORK_DIR, progress: bool = True,
                start_from: ActionCache | None = None) -> ActionCache:
    """Statuses of the first ``n_actions`` cached actions for every task, reusing work files and
    (``start_from``) the statuses of an existing cache."""
    from tqdm import tqdm

    work_dir.mkdir(parents=True, exist_ok=True)
    if start_from is not None:
        _seed_work_files(start_from, task_ids, work_dir)
    jobs = [(t, n_actions, work_dir) for t in task_ids]
    rows: dict[str, np.ndarray] = {}
    workers = workers or mp.cpu_count()
    with mp.get_context("fork").Pool(workers, worker_signals) if workers > 1 else _InProcess() \
            as pool:
        for task_id, statuses in tqdm(pool.imap_unordered(_build_one, jobs), total=len(jobs),
                                      desc=f"cache {n_actions} actions", unit="task",
                                      disable=not progress):
            rows[task_id] = statuses
    tasks = load_tasks()
    return ActionCache(cache_actions(n_actions), list(task_ids),
                       np.stack([rows[t] for t in task_ids]),
                       [task_digest(tasks[t]) for t in task_ids])
