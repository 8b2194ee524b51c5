"""Fault injection into a running graph: kill a node (or send it a signal) in the middle of an
evaluation, and measure what the run lost and how long it stalled. ``tests/test_faults.py``
asserts on it, ``bench/fault_injection.py`` prints its table."""
from __future__ import annotations

import collections
import os
import signal
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

from .graph import Graph


@dataclass
class FaultOutcome:
    victim: str  # the node killed ("" for none)
    result: object  # Evaluate.Result
    restarts: int  # the launcher's restarts of the victim during the run
    stall_s: float | None  # the longest wait for a task after the kill, less a typical task's
    gaps: list = field(default_factory=list)  # seconds between consecutive task feedbacks


def evaluate_with_fault(graph: Graph, goal, victim: str = "", after_tasks: int = 2,
                        sig: int = signal.SIGKILL, timeout: float = 600) -> FaultOutcome:
    """Run ``goal`` through ``graph``; once ``after_tasks`` tasks are done, send ``sig`` to the
    process group of node ``victim`` (its worker processes too). The launcher restarts it, and
    ``Graph.evaluate`` sends a restarted search node its goal again."""
    stamps: list[float] = []
    killed_at: list[float] = []
    before = graph.launcher.restarts.get(victim, 0)

    def on_feedback(fb):
        stamps.append(time.monotonic())
        if victim and not killed_at and fb.tasks_done >= after_tasks:
            killed_at.append(time.monotonic())
            os.killpg(graph.launcher.procs[victim].pid, sig)
    result = graph.evaluate(goal, on_feedback, timeout=timeout)
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    stall = None
    if killed_at and gaps:
        after = [killed_at[0]] + [t for t in stamps if t > killed_at[0]]
        waits = [b - a for a, b in zip(after, after[1:])]
        if waits:  # the work in flight may hide the kill for a task or two: the longest wait
            stall = max(max(waits) - statistics.median(gaps), 0.0)
    return FaultOutcome(victim, result, graph.launcher.restarts.get(victim, 0) - before, stall,
                        gaps)


def rollout_counts(mcap: Path | str) -> collections.Counter:
    """(task id, action, score) → how often the log records it: 1 everywhere when no rollout
    was lost twice or recorded twice."""
    from .offline import read_records
    return collections.Counter((r.task_id, tuple(r.action), r.score) for r in read_records(mcap))

