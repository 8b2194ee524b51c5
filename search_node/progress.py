"""What lets a long evaluation resume: ``OUT/progress.jsonl`` holds the evaluation's config, then
one line per finished task with its scores at every τ′.

A task's line is written (and synced) only after its rollouts are flushed to the MCAP log, so every
task the file names has all its rollouts on disk. A run that is killed (kill -9, a reboot) and
started again with the same config keeps the logged rollouts of those tasks, drops any others
(``recording.McapRecorder.resume``) and ranks only the tasks still to do. The reports come out as
one uninterrupted run would write them: attempts follow from the scores and the cache.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

FILE = "progress.jsonl"


def read_progress(out: Path | str) -> tuple[dict | None, dict[str, dict[int, np.ndarray]]]:
    """(the config the evaluation in ``out`` ran with, task id → τ′ → K scores) of its finished
    tasks; (None, {}) when none is recorded. A torn last line (a crash while writing it) is
    ignored: its task was not finished."""
    path = Path(out) / FILE
    if not path.exists():
        return None, {}
    lines = path.read_text().splitlines()
    config, done = json.loads(lines[0])["config"], {}
    for line in lines[1:]:
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            break
        done[entry["task_id"]] = {int(t): np.array(s, np.float64)
                                  for t, s in entry["scores"].items()}
    return config, done


def to_resume(out: Path | str, run_dirs, config: dict) -> dict[str, dict[int, np.ndarray]]:
    """The finished tasks (task id → τ′ → scores) of an unfinished evaluation of ``config`` in
    ``out``, whose logs are in ``run_dirs``; {} when there is none to resume (nothing there, or
    a finished evaluation, which a new one replaces). Another config's unfinished evaluation is
    a ValueError: going on from it would mix two evaluations in one report."""
    saved, done = read_progress(out)
    run_dirs = [Path(d) for d in run_dirs]
    if saved is None or all((d / "report.json").exists() for d in run_dirs):
        return {}
    if not all((d / "rollouts.mcap").exists() for d in run_dirs):
        return {}  # its log is gone: nothing of it can be kept
    if saved != json.loads(json.dumps(config)):
        raise ValueError(f"{out} holds an unfinished evaluation with another configuration: "
                         f"give another output directory, or delete it to start over")
    return done


class ProgressLog:
    """Appends finished tasks to ``OUT/progress.jsonl``; a fresh evaluation starts the file."""

    def __init__(self, out: Path | str, config: dict, fresh: bool):
        self.path = Path(out) / FILE
        if fresh:
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps({"config": config}) + "\n")
            os.replace(tmp, self.path)
        self._file = self.path.open("a")

    def task_done(self, task_id: str, scores: dict[int, np.ndarray]) -> None:
        # json writes -inf (invalid actions) as -Infinity and reads it back; floats round-trip.
        entry = {"task_id": task_id,
                 "scores": {str(t): [float(v) for v in s] for t, s in scores.items()}}
        self._file.write(json.dumps(entry) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()
