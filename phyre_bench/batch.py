"""Simulating a batch of actions on one task, optionally on a process pool (all cores)."""
from __future__ import annotations

import multiprocessing as mp
import signal
from collections.abc import Collection

import numpy as np

from .constants import DEFAULT_STRIDE, FEATURE_SIZE, INVALID, MAX_STEPS, SCENE_SIZE
from .processes import die_with_parent
from .render import check_resolution
from .taskset import load_tasks
from .world import simulate, simulate_batch


def padded(frames: np.ndarray, count: int) -> np.ndarray:
    """The first ``count`` frames, padded with the last one (a solved run stops early)."""
    if count == 0:
        return np.zeros((0,) + frames.shape[1:], np.uint8)
    return frames[np.minimum(np.arange(count), len(frames) - 1)]


def context_states(features: list, count: int, rows: int | None = None) -> np.ndarray:
    """Per-action object states at 1 fps (T×N×14 as ``simulate_many`` gives them; None or empty for
    an invalid action) → K×count×N×14 float32: the first ``count`` seconds, padded with the last
    one like the frames (a run solved early stops early); zeros for invalid actions. ``rows`` N:
    the task's objects + 1 (the red ball); None: read from the runs."""
    runs = [None if run is None or not len(run) else np.asarray(run, np.float32) for run in features]
    if rows is None:
        rows = next((run.shape[1] for run in runs if run is not None), 0)
    out = np.zeros((len(runs), count, rows, FEATURE_SIZE), np.float32)
    for k, run in enumerate(runs):
        if run is not None and count:
            out[k] = padded(run, count)
    return out


def _steps(n_frames: int, frames_only: bool) -> int:
    """The steps a run takes: with ``frames_only``, up to the step that records the last
    requested frame, (n_frames - 1) * stride."""
    return (n_frames - 1) * DEFAULT_STRIDE + 1 if frames_only and n_frames else MAX_STEPS


def _one(job):
    """One action's (status, frames, features), in a pool's worker."""
    task_id, action, n_frames, need_features, frames_only, resolution = job
    into = np.zeros((n_frames, resolution, resolution), np.uint8)
    result = simulate(load_tasks()[task_id], action, features=need_features,
                      max_steps=_steps(n_frames, frames_only), resolution=resolution,
                      frames_into=into)
    return result.status, into, None if result.status == INVALID else result.features


def simulate_many(task_id: str, actions: np.ndarray, n_frames: int = 0,
                  need_features: bool = False, pool=None, frames_only: bool = False,
                  resolution: int = SCENE_SIZE, features_of: Collection[int] = ()):
    """→ statuses (K int8), frames (K×n_frames×R×R, zeros for invalid), features (a list of K, or
    None when neither ``need_features`` nor ``features_of`` asks for any).

    ``frames_only``: stop after the last requested frame (statuses then only mark INVALID).
    ``resolution`` R: frames drawn straight at R px (see ``World.render``).
    ``features_of``: positions whose object states are recorded without ``need_features`` (None
    elsewhere): one run's states cost next to nothing, where a second run would cost a run."""
    if task_id not in load_tasks():
        raise KeyError(f"unknown task {task_id!r}")
    check_resolution(resolution)
    jobs = [(task_id, np.asarray(a, np.float64), n_frames, need_features or i in features_of,
             frames_only, resolution) for i, a in enumerate(actions)]
    if pool is not None and len(jobs) > 1:
        statuses, frames, features = zip(*pool.map(_one, jobs))
        frames = np.stack(frames)
    else:  # each run drawn straight into its row, all of them in one painter pass
        frames = np.zeros((len(jobs), n_frames, resolution, resolution), np.uint8)
        results = simulate_batch(load_tasks()[task_id], [action for _, action, *_ in jobs],
                                 frames, features=[job[3] for job in jobs],
                                 max_steps=_steps(n_frames, frames_only), resolution=resolution)
        statuses = [result.status for result in results]
        features = [None if result.status == INVALID else result.features for result in results]
    return (np.array(statuses, np.int8), frames,
            list(features) if need_features or len(features_of) else None)


def worker_signals() -> None:
    """A pool worker's signals: Ctrl-C reaches the whole process group, and the parent decides when
    its workers stop; the pool's SIGTERM ends a worker at once and without a traceback, also where
    the worker was forked from a command that turns SIGTERM into KeyboardInterrupt. A worker also
    dies with its parent, however that ends: once, a sim node that exited on SIGINT left one
    worker behind, asleep for good on its task queue's lock."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(mp.parent_process().pid)


def _start_worker() -> None:
    """A spawned worker's start: its signals, and what its jobs need (the simulator's imports and
    the task set, ~0.35 s) made ready as the pool starts, not in its first job, where it cost a
    graph's first two batches ~250 ms to simulate where later ones took ~20 (ad hoc)."""
    worker_signals()
    load_tasks()


def make_pool(workers: int | None = None):
    """A process pool safe to create in a threaded (ROS) process: spawned, not forked. Its workers
    load the task set as they start (``_start_worker``)."""
    return mp.get_context("spawn").Pool(workers or mp.cpu_count(), initializer=_start_worker)
