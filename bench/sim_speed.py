"""Simulation speed on one core, on the same (task, action) jobs in one run.

Averages over random valid tier-B actions (the cache's action list) on every generated template:
  status   simulate(task, action): build the world, step with the solved rule and early stop
  bare     the same worlds, built beforehand, stepped with raw cpSpaceStep for exactly the steps
           `status` took: Chipmunk's own cost, no Python logic (the goal's contact callbacks fire)
  build    World(task, ball) alone (and its release), the ball checked beforehand
  frames   simulate(task, action, frames=True): 1-fps frames at 256×256
  frames_64  the same with frames rendered straight at 64×64 (resolution=64, what the models read)
  render   frames/s of World.render at 256 and straight at 64×64, on the worlds `bare` stepped
The modes alternate template by template, so a busy machine slows all of them alike.
  python bench/sim_speed.py [--tasks-per-template 4] [--actions 50] [--out bench/results/sim_speed.json]
"""
import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from pymunk._chipmunk import lib as chipmunk

from phyre_bench.cache import cache_actions
from phyre_bench.constants import DT
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_bench.world import World, check_action, simulate, valid_mask

MODES = ("status", "bare", "build", "frames", "frames_64", "render_256", "render_64")


def bare_stepping(worlds, steps) -> float:
    """Seconds to step each world ``steps`` times straight through Chipmunk."""
    start = time.perf_counter()
    for world, n in zip(worlds, steps):
        space, step = world.space, chipmunk.cpSpaceStep
        for _ in range(n):
            step(space, DT)
    return time.perf_counter() - start


def time_template(jobs) -> tuple[dict, dict]:
    """(seconds per mode, count per mode) for one template's jobs."""
    seconds, counts = {}, {}
    start = time.perf_counter()
    steps = [simulate(task, action).steps for task, action in jobs]
    seconds["status"], counts["status"] = time.perf_counter() - start, len(jobs)
    balls = [(task, check_action(task, action)[0]) for task, action in jobs]
    start = time.perf_counter()
    for task, ball in balls:
        World(task, ball)
    seconds["build"], counts["build"] = time.perf_counter() - start, len(jobs)
    worlds = [World(task, ball) for task, ball in balls]
    seconds["bare"], counts["bare"] = bare_stepping(worlds, steps), len(jobs)
    for mode, resolution in (("frames", 256), ("frames_64", 64)):
        start = time.perf_counter()
        for task, action in jobs:
            simulate(task, action, frames=True, resolution=resolution)
        seconds[mode], counts[mode] = time.perf_counter() - start, len(jobs)
    for resolution in (256, 64):
        start = time.perf_counter()
        for world in worlds:
            world.render(resolution=resolution)
        seconds[f"render_{resolution}"] = time.perf_counter() - start
        counts[f"render_{resolution}"] = len(worlds)
    return seconds, counts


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
    total_seconds, total_counts = dict.fromkeys(MODES, 0.0), dict.fromkeys(MODES, 0)
    for template_id, group in sorted(by_template.items()):
        picked = [group[i] for i in rng.choice(len(group), min(args.tasks_per_template, len(group)),
                                               replace=False)]
        jobs = [(t, a) for t in picked for a in pool[valid_mask(t, pool)][:args.actions]]
        seconds, counts = time_template(jobs)
        rate = {mode: counts[mode] / seconds[mode] for mode in MODES}
        for mode in MODES:
            total_seconds[mode] += seconds[mode]
            total_counts[mode] += counts[mode]
        rows[template_id] = {"simulations": len(jobs), **{f"{m}_per_s": rate[m] for m in MODES}}
        print(f"{template_id}: {rate['status']:6.0f} status-only sims/s, {rate['bare']:6.0f} bare, "
              f"{rate['build']:6.0f} builds/s, {rate['frames']:5.0f} sims/s with frames "
              f"({rate['frames_64']:5.0f} at 64), render "
              f"{rate['render_256']:5.0f} frames/s at 256, {rate['render_64']:5.0f} at 64 "
              f"({len(jobs)} sims)")
    summary = {mode: total_counts[mode] / total_seconds[mode] for mode in MODES}
    ratio = summary["status"] / summary["bare"]
    print(f"all templates, per core: {summary['status']:.0f} status-only simulations/s, "
          f"{summary['bare']:.0f}/s bare stepping of the same worlds (ratio {ratio:.2f}), "
          f"{summary['build']:.0f} world builds/s, {summary['frames']:.0f} simulations/s with "
          f"1-fps frames ({summary['frames_64']:.0f} with 64-px frames); render "
          f"{summary['render_256']:.0f} frames/s at 256×256, "
          f"{summary['render_64']:.0f} at 64×64")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "command": "python bench/sim_speed.py " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if k != "out"),
        "git_revision": git_revision(), "machine": platform.processor() or platform.machine(),
        "templates": len(rows), "status_only_per_s": summary["status"],
        "bare_stepping_per_s": summary["bare"], "status_over_bare": ratio,
        "builds_per_s": summary["build"], "frames_per_s": summary["frames"],
        "frames_64_per_s": summary["frames_64"],
        "render_256_frames_per_s": summary["render_256"],
        "render_64_frames_per_s": summary["render_64"], "per_template": rows}, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
