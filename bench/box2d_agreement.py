"""How closely our pymunk world agrees with PHYRE's engine, Box2D, action by action.

  python bench/box2d_agreement.py [--per-template 100] [--random 100] [--workers N]
                                  [--out bench/results/box2d_agreement.json]

Every (task, action) below is simulated by both engines: ours (``phyre_bench.world``; its
statuses are the shipped action cache's) and Box2D with PHYRE's settings
(``phyre_bench.box2d_reference``). Overall and per template it prints

* **solved-recall**: of the actions our engine solves, the share Box2D solves too, and
  **fail-recall**: of those we fail, the share Box2D fails. The sample is half solving: per
  template ``--per-template`` solving and as many failing cached actions of random tasks;
* **random agreement**: the share of uniformly random valid actions (``--random`` per template,
  the cache's actions are uniform) on which both engines give the same status;
* **no-action agreement**: the same, with no ball, on all tasks (``--no-action-tasks`` limits it);
* **free fall**: pixels a ball falls from rest in 60 steps in each engine (the integrator alone).

Sampling is seeded (``--seed``), so a rerun simulates the same pairs. Writes the JSON with every
disagreeing no-action task listed.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from phyre_bench import box2d_reference as box2d
from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.constants import INVALID, NOT_SOLVED, SOLVED
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate

FALL_STEPS = 60


def sample(cache: ActionCache, tasks: dict, per_template: int, random: int, seed: int):
    """{kind: [(task id, action index)]} for the kinds "solving", "failing" and "random"."""
    rng = np.random.default_rng(seed)
    by_template = defaultdict(list)
    for task_id in tasks:
        by_template[tasks[task_id].template_id].append(task_id)
    jobs = {"solving": [], "failing": [], "random": []}
    for template_id in sorted(by_template):
        ids = by_template[template_id]
        for kind, count, wanted in (("solving", per_template, (SOLVED,)),
                                    ("failing", per_template, (NOT_SOLVED,)),
                                    ("random", random, (SOLVED, NOT_SOLVED))):
            pairs = [(t, int(i)) for t in ids
                     for i in np.flatnonzero(np.isin(cache.statuses_for(t), wanted))]
            if not pairs:
                continue
            picks = rng.choice(len(pairs), min(count, len(pairs)), replace=False)
            jobs[kind] += [pairs[p] for p in sorted(picks)]
    return jobs


def _both(job):
    """(ours, Box2D's) status of one (task id, action or None) job."""
    task_id, action = job
    task = load_tasks()[task_id]
    return simulate(task, action).status, box2d.simulate_status(task, action)[0]


def summarise(results) -> dict:
    """(template, kind, ours, Box2D's) rows → the rates, overall and per template."""
    def rates(rows):
        out = {}
        solving = [b for _, kind, _, b in rows if kind == "solving"]
        failing = [b for _, kind, _, b in rows if kind == "failing"]
        random = [o == b for _, kind, o, b in rows if kind == "random"]
        no_action = [o == b for _, kind, o, b in rows if kind == "no_action"]
        if solving:
            out["solved_recall"] = float(np.mean([b == SOLVED for b in solving]))
        if failing:
            out["fail_recall"] = float(np.mean([b == NOT_SOLVED for b in failing]))
        if random:
            out["random_agreement"] = float(np.mean(random))
        if no_action:
            out["no_action_agreement"] = float(np.mean(no_action))
        out["counts"] = {"solving": len(solving), "failing": len(failing), "random": len(random),
                         "no_action": len(no_action)}
        return out
    templates = sorted({row[0] for row in results})
    return {"overall": rates(results),
            "per_template": {t: rates([r for r in results if r[0] == t]) for t in templates}}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-template", type=int, default=100,
                    help="solving and as many failing cached actions per template")
    ap.add_argument("--random", type=int, default=100, help="random valid actions per template")
    ap.add_argument("--no-action-tasks", type=int, default=0,
                    help="tasks to simulate with no ball (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=mp.cpu_count())
    ap.add_argument("--out", default="bench/results/box2d_agreement.json")
    args = ap.parse_args(argv)
    if min(args.per_template, args.random, args.no_action_tasks) < 0 or args.workers < 1:
        ap.error("counts must be >= 0 and --workers >= 1")
    tasks, cache = load_tasks(), ActionCache.load(SHIPPED_CACHE)
    picked = sample(cache, tasks, args.per_template, args.random, args.seed)
    no_action = sorted(tasks)
    if args.no_action_tasks:
        no_action = no_action[::max(len(no_action) // args.no_action_tasks, 1)][:args.no_action_tasks]
    kinds = [(kind, task_id, cache.actions[index]) for kind, pairs in picked.items()
             for task_id, index in pairs] + [("no_action", task_id, None) for task_id in no_action]
    start = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        statuses = list(tqdm(pool.imap(_both, [(t, a) for _, t, a in kinds], chunksize=8),
                             total=len(kinds), desc="simulate in both engines", unit="sim",
                             mininterval=1.0))
    results = [(tasks[t].template_id, kind, int(o), int(b))
               for (kind, t, _), (o, b) in zip(kinds, statuses)]
    if any(o == INVALID or b == INVALID for _, kind, o, b in results if kind != "no_action"):
        raise SystemExit("an action valid in the cache is invalid here: the cache is stale")
    summary = summarise(results)
    summary["no_action_disagreements"] = [
        {"task": t, "ours": int(o), "box2d": int(b)}
        for (kind, t, _), (o, b) in zip(kinds, statuses) if kind == "no_action" and o != b]
    summary["free_fall"] = box2d.free_fall(FALL_STEPS)
    summary.update(command="python bench/box2d_agreement.py " + " ".join(
                       sys.argv[1:] if argv is None else argv),
                   git_revision=git_revision(), seconds=time.perf_counter() - start,
                   settings={k: vars(args)[k] for k in ("per_template", "random", "no_action_tasks",
                                                        "seed")})
    print_table(summary)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=1))
    print("wrote", out)
    return summary


def _cell(rates: dict, key: str) -> str:
    return f"{100 * rates[key]:.1f}" if key in rates else "–"


def print_table(summary: dict) -> None:
    keys = ("solved_recall", "fail_recall", "random_agreement", "no_action_agreement")
    print("| template | solved-recall % | fail-recall % | random agreement % | no-action agreement % |")
    print("|---|---|---|---|---|")
    for template, rates in [("all", summary["overall"])] + list(summary["per_template"].items()):
        print(f"| {template} | " + " | ".join(_cell(rates, k) for k in keys) + " |")
    fall = summary["free_fall"]
    print(f"free fall in {fall['steps']} steps: ours {fall['ours_px']:.3f} px, "
          f"Box2D {fall['box2d_px']:.3f} px")
    print(f"no-action disagreements: {len(summary['no_action_disagreements'])} tasks")


if __name__ == "__main__":
    main()
