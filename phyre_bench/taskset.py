"""Building candidate tasks from templates, and loading a task set's tasks
(data/tasksets/NAME/tasks.json.gz)."""
from __future__ import annotations

import gzip
import importlib
import json
from functools import lru_cache
from pathlib import Path

from .constants import TASK_SET, TASK_SET_DIR, task_set_dir
from .creator import TEMPLATE_SETS, Skip, Task, Template
from .world import initial_overlaps

TASKS_FILE = TASK_SET_DIR / "tasks.json.gz"  # the task set's own (constants.TASK_SET)
TASKSET_VERSION = 1
# Each task set's templates package (importing it registers its templates).
TEMPLATE_PACKAGES = {"spec": "phyre_bench.templates_spec", "phyre": "phyre_bench.templates_phyre"}


def templates_of(name: str) -> dict[str, Template]:
    """Task set ``name``'s templates by id (importing its package registers them)."""
    task_set_dir(name)  # the name check
    importlib.import_module(TEMPLATE_PACKAGES[name])
    return TEMPLATE_SETS[name]


def build_candidate(template: Template, params: dict, task_id: str = "") -> Task:
    """A template's task for ``params``; raises Skip if it is invalid or, in a task set that
    rejects them, objects overlap at start."""
    task = template.make(params, task_id)
    overlaps = initial_overlaps(task) if template.conventions.skip_overlaps else None
    if overlaps:
        raise Skip(f"objects overlap at the start: {overlaps}")
    return task


def buildable_candidates(template: Template, limit: int | None = None):
    """Yield (candidate number, params, task) for candidates that build, in PHYRE's shuffled order.

    The candidate number is the task's instance index NNN in its id, so ids have gaps where
    candidates were skipped or rejected, as in PHYRE.
    """
    number = 0
    for params in template.candidates():
        if limit is not None and number >= limit:
            return
        try:
            task = build_candidate(template, params, f"{template.template_id}:{number:03d}")
        except Skip:
            continue
        yield number, params, task
        number += 1


@lru_cache(maxsize=2)
def _load(path: str) -> dict:
    with gzip.open(path, "rt") as f:
        return json.load(f)


@lru_cache(maxsize=2)
def load_tasks(path: Path | str = TASKS_FILE) -> dict[str, Task]:
    """All tasks of the task set by id, in id order. Cached: the same Task objects every call
    (read-only)."""
    if not Path(path).exists():
        raise FileNotFoundError(f"{path}: no task file; `phyre-ros --task-set {TASK_SET} select` "
                                f"makes it")
    data = _load(str(path))
    if data.get("version") != TASKSET_VERSION:
        raise ValueError(f"{path}: task-set version {data.get('version')} != {TASKSET_VERSION}")
    return {t["id"]: Task.from_dict(t) for t in data["tasks"]}
