"""How this project's child processes end: with the process that started them, and what CPU
time they used (Linux)."""
from __future__ import annotations

import contextlib
import ctypes
import os
import signal
from pathlib import Path

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent_pid: int) -> None:
    """SIGKILL this process when its parent ends, however it ends (kill -9 included); at once if
    it has already ended (then this process's parent is no longer ``parent_pid``)."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), signal.SIGKILL)


def running(pid: int) -> bool:
    """Whether process ``pid`` exists (another user's included)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it runs
        return True
    return True


def process_stats() -> dict[int, tuple[int, float]]:
    """pid → (parent pid, CPU seconds used) of every process this user can read in /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        with contextlib.suppress(OSError, IndexError, ValueError):
            # The fields after the command name, which is in parentheses and may hold spaces.
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            out[int(entry.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    return out


def tree_cpu_seconds(pid: int, stats: dict[int, tuple[int, float]] | None = None) -> float:
    """CPU time (user + system) that process ``pid`` and its running descendants (a pool's
    workers) have used, from ``stats`` (``process_stats()``, read now if not given); 0 if it
    does not run."""
    stats = process_stats() if stats is None else stats
    children: dict[int, list[int]] = {}
    for child, (parent, _) in stats.items():
        children.setdefault(parent, []).append(child)
    total, todo = 0.0, [pid] if pid in stats else []
    while todo:
        one = todo.pop()
        total += stats[one][1]
        todo += children.get(one, [])
    return total
