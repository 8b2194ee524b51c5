"""Offline evaluation of the baseline agents over folds, writing a self-contained report.json.

The report holds the config, per-fold AUCCESS and success@10, their mean and std, per-template AUCCESS,
and every test task's ordered attempt statuses, so anyone can recompute the metrics.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import agents
from .folds import get_fold
from .metrics import auccess, success_at
from .revision import git_revision

AGENTS = ("rand", "mem", "optimal")


@dataclass
class EvalConfig:
    agent: str
    setup: str
    folds: list[int]
    optimal_n: int = 1000
    mem_rerank_size: int = agents.MEM_RERANK_SIZE
    cache: str = ""


def fold_attempts(config: EvalConfig, cache, seed: int) -> dict[str, list[int]]:
    """Attempt lists for every test task of one fold."""
    fold = get_fold(config.setup, seed, cache.task_ids)
    if config.agent == "rand":
        return {t: agents.rand_attempts(cache.statuses_for(t)) for t in fold.test}
    if config.agent == "optimal":
        if config.optimal_n > cache.num_actions:
            raise ValueError(f"OPTIMAL({config.optimal_n}) needs a cache of at least that many "
                             f"actions; this one has {cache.num_actions}")
        return {t: agents.optimal_attempts(cache.statuses_for(t), config.optimal_n)
                for t in fold.test}
    if config.agent == "mem":
        ranking_for = mem_rankings(config, cache, fold.train_dev, fold.test)
        return {t: agents.attempts_in_order(cache.statuses_for(t), ranking_for(t))
                for t in fold.test}
    raise ValueError(f"unknown agent {config.agent!r}; choose one of {', '.join(AGENTS)}")


def mem_rankings(config: EvalConfig, cache, train, test):
    """task id → MEM's action order. Within-template MEM ranks per template (template-aware)."""
    def ranking(rows):
        return agents.ranked(agents.mem_scores(np.stack(rows), config.mem_rerank_size))

    if config.setup == "ball_within_template":
        by_template = {g: ranking([cache.statuses_for(t) for t in train if t.startswith(g + ":")])
                       for g in {t.split(":")[0] for t in test}}
        return lambda task_id: by_template[task_id.split(":")[0]]
    shared = ranking([cache.statuses_for(t) for t in train])
    return lambda task_id: shared


def per_template(attempts: dict[str, list[int]]) -> dict[str, float]:
    groups: dict[str, list] = {}
    for task_id, statuses in attempts.items():
        groups.setdefault(task_id.split(":")[0], []).append(statuses)
    return {g: auccess(v) for g, v in sorted(groups.items())}


def evaluate(config: EvalConfig, cache) -> dict:
    folds = []
    for seed in config.folds:
        attempts = fold_attempts(config, cache, seed)
        lists = list(attempts.values())
        folds.append({"fold": seed, "auccess": auccess(lists), "success_at_10": success_at(lists, 10),
                      "num_tasks": len(lists), "per_template_auccess": per_template(attempts),
                      "attempts": attempts})
    auc = np.array([f["auccess"] for f in folds])
    s10 = np.array([f["success_at_10"] for f in folds])
    templates = sorted({g for f in folds for g in f["per_template_auccess"]})
    return {
        "config": asdict(config), "git_revision": git_revision(),
        "auccess_mean": float(auc.mean()), "auccess_std": float(auc.std()),
        "success_at_10_mean": float(s10.mean()), "success_at_10_std": float(s10.std()),
        "per_template_auccess": {g: float(np.mean([f["per_template_auccess"][g] for f in folds
                                                   if g in f["per_template_auccess"]]))
                                 for g in templates},
        "folds": folds,
    }


def write_report(report: dict, out_dir: Path | str) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.json"
    path.write_text(json.dumps(report, indent=1))
    return path
