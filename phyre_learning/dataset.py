"""Training data for the learned models (seed paper §4.1, phyre-fwd's balanced sampling): one set of
(task, action) rollouts per setup and fold, simulated once and shared by every model.

* **train**: for every training task, ``positives`` solving and ``negatives`` failing actions drawn
  (with replacement) from the action cache's statuses, so the set is balanced 50/50 as in phyre-fwd.
  Tasks without a single solving cached action are left out.
* **val**: for a spread of dev tasks, the first ``val_k`` *valid* cached actions with their statuses,
  so training can report a validation AUCCESS without simulating anything.

Each item keeps ``frames`` 1-fps colour-code frames (0, 1, …, frames−1 s; a run that ends early is
padded with its last frame), nearest-neighbour down-sampled to ``resolution``, and the object states
(T×N×14, padded with zero rows to the largest scene). On disk a set is a directory of ``.npy`` files
that training memory-maps: building fills them task by task on all cores, marks each finished task in
``done.npy``, and resumes after an interrupt.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from phyre_bench.constants import DEFAULT_STRIDE, INVALID, NOT_SOLVED, SCENE_SIZE, SHIPPED_CACHE, SOLVED
from phyre_bench.folds import get_fold
from phyre_bench.render import downsample
from phyre_bench.revision import git_revision

if TYPE_CHECKING:
    from phyre_bench.cache import ActionCache

DATA_ROOT = Path(".cache") / "train_data"
TRAIN, VAL = 0, 1


@dataclass(frozen=True)
class DataConfig:
    setup: str = "ball_within_template"
    fold: int = 0
    resolution: int = 64  # 256 for paper scale
    positives: int = 8  # per training task
    negatives: int = 8
    frames: int = 13  # 3 context + 10 predicted seconds
    train_tasks: int = 0  # 0: every training task; else a spread of this many (quick runs, tests)
    val_tasks: int = 50  # dev tasks for validation AUCCESS
    val_k: int = 100  # valid cached actions per validation task
    seed: int = 0
    cache: str = str(SHIPPED_CACHE)

    @property
    def name(self) -> str:
        subset = f"_tr{self.train_tasks}" if self.train_tasks else ""
        return (f"{self.setup}_f{self.fold}_r{self.resolution}_p{self.positives}n{self.negatives}"
                f"_t{self.frames}{subset}_v{self.val_tasks}x{self.val_k}_s{self.seed}")


@dataclass
class Plan:
    """Which actions of which tasks go into the set, decided before anything is simulated."""

    task_ids: list[str]  # one per job (a task, or its validation slice)
    splits: np.ndarray  # per job: TRAIN or VAL
    starts: np.ndarray  # per job: first item row
    actions: np.ndarray  # items × 3
    labels: np.ndarray  # items: 1 solved, 0 not
    job_of_item: np.ndarray  # items → job


def spread(task_ids: list[str], count: int) -> list[str]:
    """``count`` ids evenly spaced through ``task_ids`` (all of them for count 0)."""
    if not count or count >= len(task_ids):
        return task_ids
    return [task_ids[i] for i in np.linspace(0, len(task_ids) - 1, count).astype(int)]


def plan_digest(p: Plan) -> str:
    """8 hex digits of md5 over the tasks, actions and labels the plan puts in the set."""
    md5 = hashlib.md5("\n".join(p.task_ids).encode())
    for array in (p.splits, p.actions, p.labels):
        md5.update(np.ascontiguousarray(array).tobytes())
    return md5.hexdigest()[:8]


def plan(config: DataConfig, cache: ActionCache) -> Plan:
    fold = get_fold(config.setup, config.fold, cache.task_ids)
    rng = np.random.RandomState(config.seed)
    task_ids, splits, actions, labels, sizes = [], [], [], [], []
    for task_id in spread(list(fold.train), config.train_tasks):
        statuses = cache.statuses_for(task_id)
        pos, neg = np.flatnonzero(statuses == SOLVED), np.flatnonzero(statuses == NOT_SOLVED)
        if not len(pos) or not len(neg):
            continue
        chosen = np.concatenate([rng.choice(pos, config.positives), rng.choice(neg, config.negatives)])
        task_ids.append(task_id)
        splits.append(TRAIN)
        actions.append(cache.actions[chosen])
        labels.append((statuses[chosen] == SOLVED).astype(np.int8))
        sizes.append(len(chosen))
    for task_id in spread(list(fold.dev), config.val_tasks):
        statuses = cache.statuses_for(task_id)
        chosen = np.flatnonzero(statuses != INVALID)[:config.val_k]
        task_ids.append(task_id)
        splits.append(VAL)
        actions.append(cache.actions[chosen])
        labels.append((statuses[chosen] == SOLVED).astype(np.int8))
        sizes.append(len(chosen))
    sizes = np.array(sizes)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    return Plan(task_ids, np.array(splits, np.int8), starts, np.concatenate(actions).astype(np.float32),
                np.concatenate(labels), np.repeat(np.arange(len(sizes)), sizes))


def max_objects(task_ids) -> int:
    from phyre_bench.taskset import load_tasks

    tasks = load_tasks()
    return max(len(tasks[t].objects) for t in task_ids) + 1  # + the red ball


def _simulate_job(job):
    """One task's items → frames (n×T×R×R uint8), states (n×T×N×14 float32), object count."""
    from phyre_bench.batch import padded
    from phyre_bench.taskset import load_tasks
    from phyre_bench.world import simulate

    task_id, actions, n_frames, resolution, n_max = job
    task = load_tasks()[task_id]
    frames = np.zeros((len(actions), n_frames, resolution, resolution), np.uint8)
    states = np.zeros((len(actions), n_frames, n_max, 14), np.float32)
    n_objects = 0
    for i, action in enumerate(actions):
        # Frames past the last one kept are never needed: stop the run there.
        result = simulate(task, action, frames=True, features=True,
                          max_steps=(n_frames - 1) * DEFAULT_STRIDE + 1)
        if result.status == INVALID:
            raise ValueError(f"{task_id}: cached action {action.tolist()} is invalid")
        frames[i] = downsample(padded(result.frames, n_frames), resolution)
        feats = padded(result.features, n_frames)
        n_objects = feats.shape[1]
        states[i, :, :n_objects] = feats
    return task_id, frames, states, n_objects


class TrainingData:
    """A built set, memory-mapped: ``frames[i]`` T×R×R, ``states[i]`` T×N×14, ``labels[i]``…"""

    def __init__(self, root: Path | str):
        self.root = Path(root)
        meta = json.loads((self.root / "config.json").read_text())
        self.config = DataConfig(**meta["config"])
        index = np.load(self.root / "index.npz")
        self.task_ids = [str(t) for t in index["task_ids"]]
        self.splits, self.starts = index["splits"], index["starts"]
        self.actions, self.labels = index["actions"], index["labels"]
        self.job_of_item = index["job_of_item"]
        self.num_objects = index["num_objects"] if "num_objects" in index else None
        self.frames = np.load(self.root / "frames.npy", mmap_mode="r")
        self.states = np.load(self.root / "states.npy", mmap_mode="r")
        self.done = np.load(self.root / "done.npy")

    @property
    def complete(self) -> bool:
        return bool(self.done.all())

    def items(self, split: int) -> np.ndarray:
        return np.flatnonzero(self.splits[self.job_of_item] == split)

    def job_rows(self, job: int) -> slice:
        end = self.starts[job + 1] if job + 1 < len(self.starts) else len(self.actions)
        return slice(int(self.starts[job]), int(end))

    def item_task(self, item: int) -> str:
        return self.task_ids[self.job_of_item[item]]

    def val_groups(self) -> list[np.ndarray]:
        """Item indices of each validation task (in cache order)."""
        jobs = np.flatnonzero(self.splits == VAL)
        return [np.arange(len(self.actions))[self.job_rows(j)] for j in jobs]


def build(config: DataConfig, root: Path | None = None, workers: int | None = None,
          progress: bool = True) -> TrainingData:
    """Build (or finish building) the set for ``config``; returns it memory-mapped."""
    from tqdm import tqdm

    # Here, not at the top: the learners import this module, and a model node serving object
    # states must start without the task set that the simulation pool loads.
    from phyre_bench.batch import make_pool
    from phyre_bench.cache import ActionCache

    cache = ActionCache.load(config.cache)
    if SCENE_SIZE % config.resolution:
        raise ValueError(f"resolution must divide {SCENE_SIZE}")
    p = plan(config, cache)
    # The directory names the plan's digest too: a new task set or cache builds a new set
    # instead of silently reusing rollouts of other tasks.
    root = Path(root) if root else DATA_ROOT / f"{config.name}_{plan_digest(p)}"
    if not (root / "index.npz").exists():
        n_max = max_objects(p.task_ids)
        root.mkdir(parents=True, exist_ok=True)
        shape = (len(p.actions), config.frames)
        np.lib.format.open_memmap(root / "frames.npy", "w+", np.uint8,
                                  shape + (config.resolution, config.resolution)).flush()
        np.lib.format.open_memmap(root / "states.npy", "w+", np.float32, shape + (n_max, 14)).flush()
        np.save(root / "done.npy", np.zeros(len(p.task_ids), bool))
        (root / "config.json").write_text(json.dumps(
            {"config": asdict(config), "git_revision": git_revision(), "items": len(p.actions),
             "train_items": int((p.splits[p.job_of_item] == TRAIN).sum())}, indent=1))
        np.savez(root / "index.npz", task_ids=np.array(p.task_ids), splits=p.splits,
                 starts=p.starts, actions=p.actions, labels=p.labels, job_of_item=p.job_of_item,
                 num_objects=np.zeros(len(p.task_ids), np.int16))
    data = TrainingData(root)
    if list(data.task_ids) != p.task_ids or not np.array_equal(data.actions, p.actions):
        raise ValueError(f"{root} holds training data of other tasks or actions than {config.name} "
                         f"plans now (task set or action cache changed); build into a new directory")
    frames = np.load(root / "frames.npy", mmap_mode="r+")
    states = np.load(root / "states.npy", mmap_mode="r+")
    done = data.done.copy()
    num_objects = np.load(root / "index.npz")["num_objects"].copy()
    n_max = states.shape[2]
    todo = [j for j in range(len(data.task_ids)) if not done[j]]
    if not todo:  # built: start no workers
        return data
    jobs = ((data.task_ids[j], data.actions[data.job_rows(j)], config.frames, config.resolution,
             n_max) for j in todo)
    # Spawned, not forked: a study forks here after torch started its threads, and a forked
    # worker once hung for good on a lock one of them held, and its parent waiting for it.
    with make_pool(workers) as pool:
        results = pool.imap(_simulate_job, jobs)  # in job order
        for n_done, (j, (_, f, s, n)) in enumerate(tqdm(
                zip(todo, results), total=len(todo), unit="task",
                desc=f"training data {config.name}", disable=not progress), start=1):
            frames[data.job_rows(j)], states[data.job_rows(j)] = f, s
            num_objects[j] = n
            done[j] = True
            if n_done % 50 == 0:
                _commit(root, frames, states, done, num_objects)
    _commit(root, frames, states, done, num_objects)
    return TrainingData(root)


def _commit(root: Path, frames, states, done, num_objects) -> None:
    """Flush the arrays before marking tasks done, so an interrupt never marks a half-written task."""
    frames.flush()
    states.flush()
    index = dict(np.load(root / "index.npz"))
    index["num_objects"] = num_objects
    np.savez(root / "index.tmp.npz", **index)
    (root / "index.tmp.npz").replace(root / "index.npz")
    np.save(root / "done.tmp.npy", done)
    (root / "done.tmp.npy").replace(root / "done.npy")
