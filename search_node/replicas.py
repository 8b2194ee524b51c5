"""Replicas of one kind of node (simulators, forward models or classifiers) that a search spreads its
batches over, and the failover when one of them is lost (issue 17).

A ``Replicas`` set knows each replica by its node name, how many of the search's batches each has in
flight, and which were lost. ``call(send)`` runs one batch: it picks the live replica with the
fewest batches in flight (the first such name, so the choice is reproducible), and calls
``send(name)``. If that raises ``ReplicaLost`` (the transport's deadline passed, or the replica
left the graph), the replica is marked lost for the rest of the run and the same batch goes to
another replica. Every replica of a kind serves the same model and answers a batch with the same
bytes, so which replica answered changes nothing in the results. When none is left, ``call``
raises ``NoReplicaLeft`` with a one-line reason. Replicas found later (``offer``) get batches
from then on.

Plain Python: the search node adapts it to ROS (discovery by node name, deadlines on its calls).
"""
from __future__ import annotations

import threading
from collections import Counter
from typing import Callable, Iterable, TypeVar

T = TypeVar("T")

# The kinds of node a replica can be, and the search's parameter (role) that names each kind's node
# when it runs without replicas.
ROLE_OF_KIND = {"sim": "simulator", "fwd": "forward_model", "classifier": "classifier"}


def replica_name(kind: str, tag: str) -> str:
    """A replica's node name: its kind, then a tag no other replica in the domain has."""
    return f"{kind}_{tag}"


def replica_counts(text: str) -> dict[str, int] | None:
    """How many replicas of each kind a search waits for: "" → None (no replicas: the named
    nodes), "auto" → one of each (and every one that joins), "N" → N of each, "fwd=8,sim=1" →
    those (a kind not named: one)."""
    text = text.strip()
    if not text:
        return None
    counts = dict.fromkeys(ROLE_OF_KIND, 1)
    if text == "auto":
        return counts
    if text.isdigit() and int(text) > 0:
        return dict.fromkeys(ROLE_OF_KIND, int(text))
    for item in text.split(","):
        kind, _, count = item.partition("=")
        if kind.strip() not in ROLE_OF_KIND or not count.strip().isdigit() or int(count) < 1:
            raise ValueError(f"replicas is 'auto', a positive count or KIND=N,… with kinds "
                             f"{', '.join(ROLE_OF_KIND)}, not {text!r}")
        counts[kind.strip()] = int(count)
    return counts


def replicas_among(node_names: Iterable[str], kind: str) -> list[str]:
    """The replicas of ``kind`` among the graph's node names (a plain graph's nodes are named
    after their kind alone, so they are none)."""
    return sorted(n for n in node_names if n.startswith(f"{kind}_"))


class ReplicaLost(Exception):
    """Raised by a ``send`` whose replica did not answer in time or is gone."""


class NoReplicaLeft(RuntimeError):
    """Every replica of a kind was lost: the run cannot go on until one joins."""


class Replicas:
    def __init__(self, kind: str, names: Iterable[str] = (), per_replica: int = 2):
        if per_replica < 1:
            raise ValueError("per_replica must be at least 1")
        self.kind = kind
        self.per_replica = per_replica  # batches in flight on one replica at once
        self._changed = threading.Condition()
        self._in_flight: dict[str, int] = {}  # live replicas, in the order they were found
        self._lost: dict[str, str] = {}  # lost replica → why
        self.served: Counter = Counter()  # replica → batches it answered
        self.offer(names)

    def offer(self, names: Iterable[str]) -> list[str]:
        """Add replicas seen in the graph; a lost one stays lost. Returns those that are new."""
        with self._changed:
            new = [n for n in dict.fromkeys(names) if n not in self._in_flight and n not in self._lost]
            for name in new:
                self._in_flight[name] = 0
            if new:
                self._changed.notify_all()
            return new

    @property
    def live(self) -> list[str]:
        with self._changed:
            return list(self._in_flight)

    @property
    def lost(self) -> dict[str, str]:
        with self._changed:
            return dict(self._lost)

    @property
    def capacity(self) -> int:
        """Batches the live replicas take at once."""
        with self._changed:
            return self.per_replica * len(self._in_flight)

    def wait_for(self, count: int, timeout: float) -> bool:
        """Block until ``count`` replicas are live (False when ``timeout`` s pass first)."""
        with self._changed:
            return self._changed.wait_for(lambda: len(self._in_flight) >= count, timeout)

    def _acquire(self) -> str:
        with self._changed:
            while True:
                if not self._in_flight:
                    reasons = "; ".join(f"{n}: {why}" for n, why in self._lost.items())
                    raise NoReplicaLeft(f"no {self.kind} replica is left ({reasons or 'none found'}); "
                                        f"what is done stays recorded, and the same command "
                                        f"resumes the run once replicas serve again")
                name = min(self._in_flight, key=self._in_flight.__getitem__)
                if self._in_flight[name] < self.per_replica:
                    self._in_flight[name] += 1
                    return name
                self._changed.wait()  # all busy: the next release or offer wakes us

    def _release(self, name: str, answered: bool) -> None:
        with self._changed:
            if name in self._in_flight:
                self._in_flight[name] -= 1
            if answered:
                self.served[name] += 1
            self._changed.notify_all()

    def lose(self, name: str, reason: str) -> None:
        """Take ``name`` out of the set for the rest of the run."""
        with self._changed:
            if self._in_flight.pop(name, None) is not None:
                self._lost[name] = reason
            self._changed.notify_all()

    def call(self, send: Callable[[str], T]) -> tuple[T, str]:
        """``send(name)`` on a live replica, again on another while one is lost; returns its
        answer and the replica that gave it."""
        while True:
            name = self._acquire()
            try:
                answer = send(name)
            except ReplicaLost as err:
                self._release(name, answered=False)
                self.lose(name, str(err) or "lost")
                continue
            except BaseException:
                self._release(name, answered=False)
                raise
            self._release(name, answered=True)
            return answer, name
