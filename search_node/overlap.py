"""Run the stages of a pipeline at the same time on consecutive items: while stage 2 works on item
n, stage 1 makes item n + 1. The search's stages are simulate → rollout → score; in the graph each
is another process (and core), so a synchronous loop would leave all but one of them idle.

Each stage has ``in_flight`` threads, so up to that many of its calls are under way at once: with
two, a node gets its next request while it still answers the last one, and never waits for the
round trip between them. Every stage takes its items in order, and items come out in order. An
exception in any stage is raised to the consumer when it reaches that item; when the consumer stops
(an exception, or it stops iterating), no new stage call starts. Threads suffice: the stages wait
on service calls, worker processes or torch, all of which release the GIL.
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
    lock = threading.Lock()
    waiting = [{} for _ in stages]  # per stage: item number → (its value, its future)
    next_up = [0] * len(stages)  # per stage: the item it starts next

    def hand_on(s: int, n: int, value, done: Future) -> None:
        """Queue item n for stage s, and start in item order every item that may go next: each
        stage takes its items in order (a node sees the batches in order, and a parameter read
        at the start of a call, like the search's forward model, changes between batches only
        once), though an earlier stage may finish them out of order."""
        with lock:
            waiting[s][n] = (value, done)
            while next_up[s] in waiting[s]:
                pools[s].submit(run, s, next_up[s], *waiting[s].pop(next_up[s]))
                next_up[s] += 1

    def run(s: int, n: int, value, done: Future) -> None:
        if stopped.is_set():
            done.set_exception(CancelledError())
            return
        try:
            value = stages[s](value)
            if s + 1 == len(stages):
                done.set_result(value)
            else:
                hand_on(s + 1, n, value, done)
        except BaseException as error:  # raised to the consumer, which reaches this item
            done.set_exception(error)

    count = 0

    def start(item) -> Future:
        """The future of ``item``'s last stage."""
        nonlocal count
        done: Future = Future()
        hand_on(0, count, item, done)
        count += 1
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
