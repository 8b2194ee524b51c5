"""Baseline agents on the action cache (spec §7): RAND, MEM, OPTIMAL(N).

An agent turns a test task into the ordered statuses of its attempts. Every agent reads statuses from
the cache, so they are exact and cheap; invalid cached actions are skipped, as PHYRE's evaluator ignores
invalid attempts.
"""
from __future__ import annotations

import numpy as np

from .metrics import MAX_ATTEMPTS, NOT_SOLVED, SOLVED

MEM_RERANK_SIZE = 1000  # PHYRE's final mem_rerank_size for tier B


def attempts_in_order(statuses: np.ndarray, order) -> list[int]:
    """Try cached actions in ``order`` until solved or 100 valid attempts; skip invalid ones."""
    out: list[int] = []
    for i in order:
        s = int(statuses[i])
        if s == 0:
            continue
        out.append(s)
        if s == SOLVED or len(out) == MAX_ATTEMPTS:
            break
    return out


def rand_attempts(statuses: np.ndarray) -> list[int]:
    """RAND: the cache's fixed random order, which is uniform random valid actions."""
    return attempts_in_order(statuses, range(len(statuses)))


def optimal_attempts(statuses: np.ndarray, n: int) -> list[int]:
    """OPTIMAL(N): one SOLVED attempt if any of the first N cached actions solves, else NOT_SOLVED."""
    return [SOLVED if (np.asarray(statuses[:n]) == SOLVED).any() else NOT_SOLVED]


def mem_scores(train_statuses: np.ndarray, size: int = MEM_RERANK_SIZE) -> np.ndarray:
    """MEM's score per action: positives / (positives + negatives + 1) over training tasks."""
    s = np.asarray(train_statuses)[:, :size]
    positives = (s == SOLVED).sum(axis=0)
    negatives = (s == NOT_SOLVED).sum(axis=0)
    return positives / (positives + negatives + 1.0)


def ranked(scores: np.ndarray) -> np.ndarray:
    """Action indices by descending score; ties keep the cache order (stable sort)."""
    return np.argsort(-np.asarray(scores), kind="stable")
