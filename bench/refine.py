"""Does sampling again around the best-scored actions beat ranking a fixed sample of the same size?

  python bench/refine.py [--k 100] [--seed 1] [--tasks-per-template 0] [--agent dec_joint]

On fold 0's test tasks, in-process, the agent ranks ``uniform:SEED`` (K actions from PHYRE's action
generator: the fixed set) and ``refine:SEED`` (the first half of those, then as many rollouts again
drawn around the first round's best-scored actions: the same number of rollouts). Statuses come
from the simulator in both. Prints both AUCCESS values and their paired difference per task, with
a 95 % bootstrap interval over tasks (10,000 resamples), and the wins, losses and ties.
Writes bench/results/refine.json with every task's AUCCESS, the config and the revision.
"""
from __future__ import annotations

import argparse
import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from rank_speed import AGENTS, FOLD, SETUP, search_config  # bench/ is this script's first path

from phyre_bench.batch import make_pool
from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.metrics import auccess
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from search_node.pipeline import InProcessPipeline
from search_node.search import run_search, select_tasks

RESAMPLES = 10_000


def paired_interval(differences: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of the mean of per-task differences."""
    rng = np.random.RandomState(seed)
    means = differences[rng.randint(len(differences), size=(RESAMPLES, len(differences)))].mean(1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--agent", default="dec_joint", choices=sorted(AGENTS))
    ap.add_argument("--k", type=int, default=100, help="actions per task (the rollout budget)")
    ap.add_argument("--seed", type=int, default=1, help="PHYRE's default action-space seed")
    ap.add_argument("--tasks-per-template", type=int, default=0, help="0: all test tasks")
    ap.add_argument("--out", default="bench/results/refine.json")
    args = ap.parse_args()
    agent = AGENTS[args.agent]
    base = replace(search_config(agent, args.k), tasks_per_template=args.tasks_per_template)
    cache = ActionCache.load(SHIPPED_CACHE)
    tasks = select_tasks(base, list(load_tasks()))
    reports = {}
    with make_pool() as pool:
        pipeline = InProcessPipeline(agent.fwd, agent.classifier, pool=pool)
        for mode in ("uniform", "refine"):
            config = replace(base, actions=f"{mode}:{args.seed}")
            reports[mode] = run_search(config, cache, pipeline, task_ids=tasks)
            print(f"{mode}:{args.seed}: AUCCESS {100 * reports[mode]['auccess']:.2f} on "
                  f"{len(tasks)} tasks ({reports[mode]['seconds']:.0f} s)", flush=True)
    per_task = {mode: np.array([auccess([reports[mode]["attempts"][t]]) for t in tasks])
                for mode in reports}
    difference = per_task["refine"] - per_task["uniform"]
    low, high = paired_interval(difference)
    wins, losses = int((difference > 0).sum()), int((difference < 0).sum())
    print(f"refine − uniform: {100 * difference.mean():+.2f} AUCCESS points, 95 % interval "
          f"[{100 * low:+.2f}, {100 * high:+.2f}] over {len(tasks)} tasks (paired bootstrap); "
          f"refine better on {wins}, worse on {losses}, equal on {len(tasks) - wins - losses}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "command": "python bench/refine.py " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if k != "out"),
        "git_revision": git_revision(), "setup": SETUP, "fold": FOLD, "agent": asdict(agent),
        "tasks": tasks, "auccess": {m: reports[m]["auccess"] for m in reports},
        "optimal_auccess": {m: reports[m]["optimal_auccess"] for m in reports},
        "difference": float(difference.mean()), "interval_95": [low, high],
        "wins": wins, "losses": losses,
        "per_task_auccess": {m: per_task[m].tolist() for m in per_task}}, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
