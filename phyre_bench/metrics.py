"""AUCCESS and success@k exactly as PHYRE computes them (spec §5).

Per task, an attempt list holds the statuses of its valid attempts in order (SOLVED = 1, NOT_SOLVED =
-1); invalid attempts are never counted and at most 100 valid attempts are allowed.
"""
from __future__ import annotations

import math

import numpy as np

MAX_ATTEMPTS = 100
SOLVED, NOT_SOLVED, INVALID = 1, -1, 0


def clean_attempts(statuses) -> list[int]:
    """Drop invalid attempts and everything after the first solve; check the 100-attempt budget."""
    out = []
    for s in statuses:
        s = int(s)
        if s == INVALID:
            continue
        if s not in (SOLVED, NOT_SOLVED):
            raise ValueError(f"unknown status {s}")
        out.append(s)
        if s == SOLVED:
            break
    if len(out) > MAX_ATTEMPTS:
        raise ValueError(f"{len(out)} valid attempts on one task; at most {MAX_ATTEMPTS} count")
    return out


def solved_at(statuses) -> int | None:
    """1-based index of the first solving valid attempt, or None."""
    attempts = clean_attempts(statuses)
    return len(attempts) if attempts and attempts[-1] == SOLVED else None


def success_curve(attempt_lists) -> np.ndarray:
    """s_k for k = 1..100: share of tasks solved within their first k valid attempts."""
    n = len(attempt_lists)
    if n == 0:
        raise ValueError("no tasks to score")
    curve = np.zeros(MAX_ATTEMPTS)
    for statuses in attempt_lists:
        k = solved_at(statuses)
        if k is not None:
            curve[k - 1:] += 1
    return curve / n


def auccess(attempt_lists) -> float:
    """Σ_k w_k s_k / Σ_k w_k with w_k = ln(k+1) − ln(k), k = 1..100."""
    k = np.arange(1, MAX_ATTEMPTS + 1)
    weights = np.log(k + 1) - np.log(k)
    return float((weights * success_curve(attempt_lists)).sum() / math.log(MAX_ATTEMPTS + 1))


def success_at(attempt_lists, k: int) -> float:
    return float(success_curve(attempt_lists)[k - 1])
