"""Run the stages of a pipeline at the same time on consecutive items: while stage 2 works on item
n, stage 1 makes item n + 1. The search's stages are simulate → rollout → score; in the graph each
is another process (and core), so a synchronous loop would leave all but one of them idle.

Each stage has ``in_flight`` threads, so up to that many of its calls are under way at once: with
two, a node gets its next request while it still answers the last one, and never waits for the
round trip between them. Every stage starts its items in order, and items come out in order. Two
calls of a stage under way at once may still reach a point in their work out of order (item n + 1
may compress a smaller batch and send it first); a stage that must do something in item order, as
the search's stages send their requests, brackets it with ``wait_turn()`` and ``end_turn()``. An
exception in any stage is raised to the consumer when it reaches that item; when the consumer stops
(an exception, or it stops iterating), no new stage call starts. Threads suffice: the stages wait
on service calls, worker processes or torch, all of which release the GIL.
"""
from __future__ import annotations

import threading
from collections import deque
from concurrent.futures import CancelledError, Future, ThreadPoolExecutor
from typing import Callable, Iterable, Iterator


class _Turns:
    """One stage's turns: item n's turn comes once every earlier item of the stage has ended its
    turn, or its stage call has ended, or it will never reach the stage (it failed before)."""

    def __init__(self, stopped: threading.Event):
        self._changed = threading.Condition()
        self._ended: set[int] = set()
        self._next = 0  # the item whose turn it is
        self._stopped = stopped

    def wait(self, n: int) -> None:
        with self._changed:
            # _next > n: item n ended its turn already (a call's second request has no turn)
            self._changed.wait_for(lambda: self._next >= n or self._stopped.is_set())
            if self._next < n:
                raise CancelledError()  # the consumer is gone: an earlier item may never come

    def end(self, n: int) -> None:
        with self._changed:
            if n >= self._next:  # not ended before (by end_turn, then by its call's end)
                self._ended.add(n)
            while self._next in self._ended:
                self._ended.remove(self._next)
                self._next += 1
            self._changed.notify_all()

    def wake(self) -> None:
        """Let every waiter see that the consumer stopped."""
        with self._changed:
            self._changed.notify_all()


_current = threading.local()  # in a stage's thread: (its _Turns, the item it works on)


def wait_turn() -> None:
    """In a stage call: block until every earlier item of this stage has ended its turn (its
    ``end_turn()``, or its call's end). Outside ``overlapped``, returns at once."""
    turn = getattr(_current, "turn", None)
    if turn is not None:
        turn[0].wait(turn[1])


def end_turn() -> None:
    """In a stage call: let the stage's next item take its turn (at the latest, when this call
    ends). Outside ``overlapped``, nothing."""
    turn = getattr(_current, "turn", None)
    if turn is not None:
        turn[0].end(turn[1])


def overlapped(items: Iterable, stages: list[Callable], in_flight: int = 2) -> Iterator:
    """Yield ``stages[-1](…stages[0](item))`` for every item, in order, the stages overlapping."""
    if in_flight < 1:
        raise ValueError("in_flight must be at least 1")
    pools = [ThreadPoolExecutor(in_flight, thread_name_prefix=f"stage{i}")
             for i in range(len(stages))]
    stopped = threading.Event()
    turns = [_Turns(stopped) for _ in stages]
    lock = threading.Lock()
    waiting = [{} for _ in stages]  # per stage: item number → (its value, its future)
    next_up = [0] * len(stages)  # per stage: the item it starts next

    def hand_on(s: int, n: int, value, done: Future) -> None:
        """Queue item n for stage s, and start in item order every item that may go next: each
        stage starts its items in order, though an earlier stage may finish them out of order."""
        with lock:
            waiting[s][n] = (value, done)
            while next_up[s] in waiting[s]:
                pools[s].submit(run, s, next_up[s], *waiting[s].pop(next_up[s]))
                next_up[s] += 1

    def run(s: int, n: int, value, done: Future) -> None:
        _current.turn = (turns[s], n)
        try:
            if stopped.is_set():
                raise CancelledError()
            value = stages[s](value)
        except BaseException as error:  # raised to the consumer, which reaches this item
            done.set_exception(error)
            for later in turns[s + 1:]:  # item n goes no further: its turns there are over
                later.end(n)
            return
        finally:
            _current.turn = None
            turns[s].end(n)
        try:
            if s + 1 == len(stages):
                done.set_result(value)
            else:
                hand_on(s + 1, n, value, done)
        except RuntimeError as error:  # the next stage's pool is shut down: the consumer stopped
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
        for turn in turns:
            turn.wake()
        for pool in pools:
            pool.shutdown(wait=True)
