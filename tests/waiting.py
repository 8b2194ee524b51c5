"""Waiting for a state change another process makes and that no message announces."""
import time


def until(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        time.sleep(0.05)  # polling the file system for a state change, bounded by the deadline
