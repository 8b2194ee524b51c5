"""Rank-by-forward-prediction evaluation (the seed paper's agent, §3): for every test task, take the
cache's first K actions, simulate the τ context frames, roll the forward model out for τ′ seconds, score
each rollout with the classifier, and attempt the actions in score order.

The loop is written against a ``Pipeline`` (simulate → rollout → score, each on a batch), so the same
code runs in-process and through the ROS graph; only the pipeline differs. Statuses of the attempts come
from the action cache. The report extends ``phyre-ros eval``'s with OPTIMAL(K) and RAND on the same
tasks.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from typing import Callable, Protocol

import numpy as np

from phyre_bench import agents
from phyre_bench.baselines import per_template
from phyre_bench.constants import INVALID
from phyre_bench.folds import get_fold
from phyre_bench.metrics import auccess, success_at
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_models.interfaces import trim_latents


@dataclass
class SearchConfig:
    setup: str = "ball_within_template"
    fold: int = 0
    tasks_per_template: int = 2  # 0: every test task
    tasks: tuple = ()  # an explicit subset of task ids instead of the fold's test tasks
    k: int = 100  # actions ranked per task (the cache's first K)
    tau: int = 3  # context frames (seconds)
    tau_prime: int = 10  # predicted seconds
    batch: int = 50  # actions per service call
    fwd: str = "oracle"
    classifier: str = "touch"
    gt_samples: int = 4  # rollouts per task whose ground-truth frames are recorded (for FPA)
    record_latents: bool = False  # also record the forward model's latents (large for pixel models)


@dataclass
class Rollout:
    """One scored rollout, as the recorder stores it."""

    task_id: str
    action: np.ndarray  # 3
    model: str
    model_version: str
    context: np.ndarray  # τ×H×W
    predicted: np.ndarray  # τ′×H×W
    score: float
    gt_status: int  # from the cache
    gt_frames: np.ndarray | None  # τ′×H×W when sampled
    timings_ms: dict
    latents: np.ndarray | None = None  # the forward model's, when config.record_latents


class Pipeline(Protocol):
    def simulate(self, task_id: str, actions: np.ndarray, frames: int) -> tuple[np.ndarray, np.ndarray]:
        """→ (statuses K, K×frames×H×W colour-code frames at 1 fps, padded with the last frame)."""

    def rollout(self, task_id: str, actions: np.ndarray, context: np.ndarray, tau_prime: int
                ) -> tuple[np.ndarray, np.ndarray | None, str, str]:
        """→ (K×τ′×H×W predicted frames, latents or None, model name, model version)."""

    def score(self, frames: np.ndarray, latents: np.ndarray | None, actions: np.ndarray,
              lengths: list[int]) -> np.ndarray:
        """K×T×H×W frames (context + rollout), the forward model's latents, K×3 actions → P×K
        scores: each rollout scored on its first n frames for every n of the P ``lengths``."""


def run_dir(out, tau_prime: int, sweep: bool):
    """Where one τ′'s report.json and rollouts.mcap go: OUT, or OUT/tau_prime_N/ in a sweep."""
    return out / f"tau_prime_{tau_prime}" if sweep else out


def select_tasks(config: SearchConfig, task_ids) -> list[str]:
    if config.tasks:
        unknown = sorted(set(config.tasks) - set(task_ids))
        if unknown:
            raise ValueError(f"unknown tasks {unknown[:5]}")
        return list(config.tasks)
    test = get_fold(config.setup, config.fold, task_ids).test
    if config.tasks_per_template <= 0:
        return list(test)
    chosen, count = [], {}
    for task_id in test:
        template = task_id.split(":")[0]
        if count.get(template, 0) < config.tasks_per_template:
            chosen.append(task_id)
            count[template] = count.get(template, 0) + 1
    return chosen


def rank_task(config: SearchConfig, pipeline: Pipeline, task_id: str, actions: np.ndarray,
              statuses: np.ndarray, record: Callable[[int, Rollout], None] | None = None,
              tau_primes: tuple = ()) -> dict[int, np.ndarray]:
    """Scores of the K actions at each τ′ of ``tau_primes`` (default: ``config.tau_prime``);
    invalid actions get -inf and are never rolled out. ``record(τ′, rollout)`` sees every rollout.

    The forward model runs once, for the largest τ′: a model predicts each second from the seconds
    before it only, so the first τ′ seconds of a longer rollout are the τ′ rollout (tested for every
    model), and each shorter τ′ is scored on that prefix, all in one classifier call. A sweep
    costs one rollout, not seven. Timings in the records are per action and shared by the τ′s."""
    tau_primes = sorted(set(tau_primes or (config.tau_prime,)))
    horizon = tau_primes[-1]
    scores = {tau_prime: np.full(len(actions), -np.inf) for tau_prime in tau_primes}
    valid = np.flatnonzero(statuses != INVALID)
    # Ground truth of the first few rollouts, for FPA: one extra small simulate call per task.
    sampled = valid[:config.gt_samples] if record is not None else valid[:0]
    truth = {}
    if len(sampled):
        _, gt = pipeline.simulate(task_id, actions[sampled], config.tau + horizon)
        truth = {int(i): gt[j, config.tau:] for j, i in enumerate(sampled)}
    for start in range(0, len(valid), config.batch):
        idx = valid[start:start + config.batch]
        t0 = time.perf_counter()
        _, context = pipeline.simulate(task_id, actions[idx], config.tau)
        t1 = time.perf_counter()
        predicted, latents, model, version = pipeline.rollout(task_id, actions[idx], context,
                                                              horizon)
        t2 = time.perf_counter()
        # One classifier call scores every τ′ (latents are trimmed with the frames).
        all_scores = pipeline.score(np.concatenate([context, predicted], axis=1), latents,
                                    actions[idx], [config.tau + t for t in tau_primes])
        t3 = time.perf_counter()
        per_item = {"simulate": 1e3 * (t1 - t0) / len(idx), "rollout": 1e3 * (t2 - t1) / len(idx),
                    "score": 1e3 * (t3 - t2) / len(idx)}
        for tau_prime, batch_scores in zip(tau_primes, all_scores):
            scores[tau_prime][idx] = batch_scores
            if record is None:
                continue
            kept = trim_latents(latents, horizon - tau_prime)
            for j, i in enumerate(idx):
                recorded = kept[j] if config.record_latents and kept is not None else None
                gt_frames = truth[int(i)][:tau_prime] if int(i) in truth else None
                record(tau_prime, Rollout(task_id, actions[i], model, version, context[j],
                                          predicted[j, :tau_prime], float(batch_scores[j]),
                                          int(statuses[i]), gt_frames, per_item, recorded))
    return scores


def run_search(config: SearchConfig, cache, pipeline: Pipeline,
               record: Callable[[Rollout], None] | None = None,
               progress: Callable[[int, int, str], None] | None = None,
               task_ids: list[str] | None = None) -> dict:
    """Evaluate ``config`` on its fold's test tasks; returns the report dictionary."""
    reports = run_sweep(config, cache, pipeline, (config.tau_prime,),
                        record and (lambda _, rollout: record(rollout)), progress, task_ids)
    return reports[config.tau_prime]


def run_sweep(config: SearchConfig, cache, pipeline: Pipeline, tau_primes: tuple,
              record: Callable[[int, Rollout], None] | None = None,
              progress: Callable[[int, int, str], None] | None = None,
              task_ids: list[str] | None = None) -> dict[int, dict]:
    """Evaluate ``config`` at every τ′ of ``tau_primes`` from one rollout per action (``rank_task``);
    returns one report per τ′, each as ``run_search`` would write it for that τ′ alone."""
    if not 1 <= config.k <= cache.num_actions:
        raise ValueError(f"k must be in 1..{cache.num_actions} (the cache's actions)")
    if config.tau < 1 or min(tau_primes, default=-1) < 0:
        raise ValueError("tau must be >= 1 and every tau_prime >= 0")
    tasks = task_ids if task_ids is not None else select_tasks(config, list(load_tasks()))
    actions = cache.actions[:config.k]
    ranked = {tau_prime: {} for tau_prime in tau_primes}
    start = time.perf_counter()
    for n, task_id in enumerate(tasks):
        statuses = cache.statuses_for(task_id)
        scores = rank_task(config, pipeline, task_id, actions, statuses[:config.k], record,
                           tuple(tau_primes))
        for tau_prime, task_scores in scores.items():
            ranked[tau_prime][task_id] = agents.attempts_in_order(statuses[:config.k],
                                                                  agents.ranked(task_scores))
        if progress:
            progress(n + 1, len(tasks), task_id)
    elapsed = time.perf_counter() - start
    valid_actions = sum(int((cache.statuses_for(t)[:config.k] != INVALID).sum()) for t in tasks)
    return {tau_prime: {
        **ranking_report(asdict(replace(config, tau_prime=tau_prime)), attempts, cache, config.k),
        # a sweep's time is shared by its τ′ values: the rollout is made once, for the largest
        "seconds": elapsed, "actions_scored_per_s": valid_actions / elapsed if elapsed else None,
        "sweep": sorted(tau_primes)} for tau_prime, attempts in ranked.items()}


def ranking_report(config: dict, attempts: dict[str, list[int]], cache, k: int) -> dict:
    """The report of an agent that ranks each task's first K cached actions: AUCCESS and
    success@10 of its ``attempts`` (task id → statuses in order), next to OPTIMAL(K) and RAND on
    the same tasks, and every attempt list, so anyone can recompute the metrics."""
    lists = list(attempts.values())
    statuses = [cache.statuses_for(task_id) for task_id in attempts]
    return {"config": config, "git_revision": git_revision(), "num_tasks": len(lists),
            "auccess": auccess(lists), "success_at_10": success_at(lists, 10),
            "optimal_auccess": auccess([agents.optimal_attempts(s, k) for s in statuses]),
            "rand_auccess": auccess([agents.rand_attempts(s) for s in statuses]),
            "per_template_auccess": per_template(attempts), "attempts": attempts}
