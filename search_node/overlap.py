"""Run the stages of a pipeline at the same time on consecutive items: while stage 2 works on item
n, stage 1 makes item n + 1. The search's stages are simulate → rollout → score; in the graph each
is another process (and core), so a synchronous loop would leave all but one of them idle.

Each stage runs in a thread of its own and hands its results on through a queue of ``depth``
items. Items come out in order. An exception in any stage (or in the consumer) stops every stage
and is raised to the consumer. Threads suffice: the stages wait on service calls, worker
processes or torch, all of which release the GIL.
"""
from __future__ import annotations

import queue
import threading
from typing import Callable, Iterable, Iterator

_DONE = object()


class _Failed:
    def __init__(self, error: BaseException):
        self.error = error


def overlapped(items: Iterable, stages: list[Callable], depth: int = 1) -> Iterator:
    """Yield ``stages[-1](…stages[0](item))`` for every item, in order, the stages overlapping."""
    stop = threading.Event()
    queues = [queue.Queue(maxsize=depth) for _ in stages]

    def put(q: queue.Queue, value) -> bool:
        while not stop.is_set():
            try:
                q.put(value, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def get(q: queue.Queue):
        while not stop.is_set():
            try:
                return q.get(timeout=0.1)
            except queue.Empty:
                continue
        return _DONE

    def run(stage: Callable, source: Callable[[], object], out: queue.Queue) -> None:
        while True:
            try:
                value = source()
            except BaseException as error:
                value = _Failed(error)
            if value is _DONE or isinstance(value, _Failed):
                put(out, value)
                return
            try:
                value = stage(value)
            except BaseException as error:  # handed to the consumer, which re-raises it
                put(out, _Failed(error))
                return
            if not put(out, value):
                return

    feed = iter(items)

    def first_source():
        return next(feed, _DONE)

    sources = [first_source] + [lambda q=q: get(q) for q in queues[:-1]]
    threads = [threading.Thread(target=run, args=(stage, source, out), daemon=True,
                                name=f"stage-{i}")
               for i, (stage, source, out) in enumerate(zip(stages, sources, queues))]
    for thread in threads:
        thread.start()
    try:
        while True:
            value = get(queues[-1])
            if value is _DONE:
                return
            if isinstance(value, _Failed):
                raise value.error
            yield value
    finally:
        stop.set()
        for thread in threads:
            thread.join()
