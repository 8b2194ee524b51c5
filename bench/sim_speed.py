"""Simulation speed on one core: status-only (with early stop) and with frames at 1 fps.

Averages over random valid tier-B actions (the cache's action list) on every generated template.
  python bench/sim_speed.py [--tasks-per-template 4] [--actions 50] [--out bench/results/sim_speed.json]
"""
import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from phyre_bench.cache import cache_actions
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate, valid_mask


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks-per-template", type=int, default=4)
    ap.add_argument("--actions", type=int, default=50, help="valid actions per task")
    ap.add_argument("--out", default="bench/results/sim_speed.json")
    args = ap.parse_args()
    tasks = load_tasks()
    by_template = {}
    for task_id, task in tasks.items():
        by_template.setdefault(task.template_id, []).append(task)
    pool = cache_actions(5000)
    rng = np.random.RandomState(0)
    rows = {}
    total = {"status": [0, 0.0], "frames": [0, 0.0]}
    for template_id, group in sorted(by_template.items()):
        picked = [group[i] for i in rng.choice(len(group), min(args.tasks_per_template, len(group)),
                                               replace=False)]
        jobs = [(t, a) for t in picked for a in pool[valid_mask(t, pool)][:args.actions]]
        timings = {}
        for mode in ("status", "frames"):
            start = time.perf_counter()
            for task, action in jobs:
                simulate(task, action, frames=mode == "frames")
            elapsed = time.perf_counter() - start
            timings[mode] = len(jobs) / elapsed
            total[mode][0] += len(jobs)
            total[mode][1] += elapsed
        rows[template_id] = {"simulations": len(jobs), "status_per_s": timings["status"],
                             "frames_per_s": timings["frames"]}
        print(f"{template_id}: {timings['status']:7.0f} status-only sims/s, "
              f"{timings['frames']:6.0f} sims/s with frames ({len(jobs)} sims)")
    summary = {mode: n / t for mode, (n, t) in total.items()}
    print(f"all templates: {summary['status']:.0f} status-only simulations/s per core, "
          f"{summary['frames']:.0f} with 1-fps frames")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "command": "python bench/sim_speed.py " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if k != "out"),
        "git_revision": git_revision(), "machine": platform.processor() or platform.machine(),
        "templates": len(rows), "status_only_per_s": summary["status"],
        "frames_per_s": summary["frames"], "per_template": rows}, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
