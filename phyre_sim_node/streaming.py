"""Which calls' rollouts the simulator node streams: one of every Nth task it simulates. Plain
Python, no ROS: ``node.py`` publishes what this picks."""
from __future__ import annotations

import threading
from collections import deque

# The search keeps two ``simulate`` calls in flight, so at a task boundary the calls of the
# previous task and the next one interleave (A, B, A): a task seen among the last two is not new.
RECENT_TASKS = 2


class StreamPicker:
    """Picks the calls to stream: the first call with frames on every ``every``-th new task
    (the first task included; 0: none), whose first action is streamed if valid, else the next
    call's. Thread-safe: the node serves calls on several threads."""

    def __init__(self):
        self._lock = threading.Lock()
        self._recent: deque[str] = deque(maxlen=RECENT_TASKS)
        self._tasks_seen = 0
        self._wanted: str | None = None  # the task whose rollout is still to be streamed

    def claim(self, task_id: str, every: int, has_frames: bool) -> bool:
        """Whether this call streams its first action; True hands the task's turn to this call."""
        with self._lock:
            if task_id not in self._recent:
                self._recent.append(task_id)
                if every > 0 and self._tasks_seen % every == 0:
                    self._wanted = task_id
                self._tasks_seen += 1
            if every > 0 and has_frames and self._wanted == task_id:
                self._wanted = None
                return True
            return False

    def give_back(self, task_id: str) -> None:
        """The claimed first action was invalid (nothing to show): a later call of the task
        streams instead, unless another task has been picked since."""
        with self._lock:
            if self._wanted is None and task_id in self._recent:
                self._wanted = task_id

