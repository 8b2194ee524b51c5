"""Run the stages of a pipeline at the same time on consecutive items: while stage 2 works on item
n, stage 1 makes item n + 1. The search's stages are simulate → rollout → score; in the graph each
is another process (and core), so a synchronous loop would leave all but one of them idle.

Each stage has ``in_flight`` threads, so up to that many of its calls are under way at once: with
two, a node gets its next request while it still answers the last one, and never waits for the
round trip between them. Items come out in order. An exception in any stage is raised to the
consumer when it reaches that item; when the consumer stops (an exception, or it stops iterating),
no new stage call starts. Threads suffice: the stages wait on service calls, worker processes or
torch, all of which release the GIL.
"""
from __future__ import annotations

import threading
from collections import deque
from concurrent.futures import CancelledError, Future, ThreadPoolExecutor
from typing import Callable, Iterable, Iterator


def overlapped(items: Iterable, stages: list[Callable], in_flight: int = 2) -> Iterator:
    """Yield ``stages[-1](…stages[0](item))`` for every item, in order, the stages overlapping."""
    if in_flight < 1:
        raise ValueError("in_flight must be at least 1")
    pools = [ThreadPoolExecutor(in_flight, thread_name_prefix=f"stage{i}")
             for i in range(len(stages))]
    stopped = threading.Event()

    def start(item) -> Future:
        """The future of ``item``'s last stage; each stage is handed on when the one before ends."""
        done: Future = Future()

        def run(s: int, value) -> None:
            if stopped.is_set():
                done.set_exception(CancelledError())
                return
            try:
                value = stages[s](value)
                if s + 1 == len(stages):
                    done.set_result(value)
                else:
                    pools[s + 1].submit(run, s + 1, value)
            except BaseException as error:  # raised to the consumer, which reaches this item
                done.set_exception(error)

        pools[0].submit(run, 0, item)
        return done

    window = len(stages) * in_flight  # items under way at once: every stage kept busy
    pending: deque[Future] = deque()
    feed = iter(items)
    try:
        while True:
            while len(pending) < window:
                item = next(feed, feed)
                if item is feed:
                    break
                pending.append(start(item))
            if not pending:
                return
            yield pending.popleft().result()
    finally:
        stopped.set()
        for pool in pools:
            pool.shutdown(wait=True)
