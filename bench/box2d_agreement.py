"""How closely our pymunk world agrees with PHYRE's engine, Box2D, action by action.

  python bench/box2d_agreement.py [--per-template 100] [--random 100] [--candidates 2000]
                                  [--physics box2d_like | --physics idle_speed=0.06,... | --sweep]
                                  [--workers N] [--out bench/results/box2d_agreement.json]

Every (task, action) below is simulated by both engines: ours (``phyre_bench.world`` with the
physics asked for, by default the shipped one) and Box2D with PHYRE's settings
(``phyre_bench.box2d_reference``). Overall and per template it prints

* **solved-recall**: of the actions our engine solves, the share Box2D solves too, and
  **fail-recall**: of those we fail, the share Box2D fails. The sample is half solving: per template
  up to ``--per-template`` actions our engine solves and as many it fails, taken in order from
  ``--candidates`` uniformly random valid (task, cached action) pairs of the template. Each physics
  draws its sample by its own statuses, so variants are compared fairly;
* **random agreement**: the share of the first ``--random`` candidates per template (uniform
  valid actions) on which both engines give the same status;
* **no-action agreement**: the same with no ball, on every task (``--no-action-tasks`` limits it);
* **free fall**: pixels a ball falls from rest in 60 steps in each engine (the integrator alone);
* **knife edge**: of the solving and failing actions the engines disagree on, the share where moving
  the ball 1 px (left, right, down or up) changes the outcome in either engine.

``--physics`` names one variant: ``shipped``, ``box2d_like`` (``phyre_bench.world.BOX2D_LIKE``) or
``field=value`` pairs of ``phyre_bench.world.Physics``. ``--sweep`` measures the shipped physics,
each of BOX2D_LIKE's changes alone, and all of them together, on the same candidates. Sampling is
seeded (``--seed``). The JSON lists, per variant, every task whose no-action outcome differs.
"""
from __future__ import annotations

import argparse
import dataclasses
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
from phyre_bench.constants import INVALID, NOT_SOLVED, SCENE_SIZE, SOLVED
from phyre_bench.figures import cut
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_bench.world import BOX2D_LIKE, SHIPPED_PHYSICS, Physics, simulate

FALL_STEPS = 60
NO_BALL = -1  # the action index of a no-action job


def parse_physics(text: str) -> Physics:
    if text == "shipped":
        return SHIPPED_PHYSICS
    if text == "box2d_like":
        return BOX2D_LIKE
    fields = {f.name: f.type for f in dataclasses.fields(Physics)}
    values = {}
    for pair in text.split(","):
        name, _, value = pair.partition("=")
        if name not in fields or not value:
            raise ValueError(f"{pair!r}: expected field=value with a field of Physics "
                             f"({', '.join(fields)}), or shipped / box2d_like")
        if fields[name] == "bool":
            if value not in ("0", "1", "false", "true"):
                raise ValueError(f"{pair!r}: {name} is 0/1 or false/true")
            values[name] = value in ("1", "true")
        else:
            try:
                values[name] = int(value) if fields[name] == "int" else float(value)
            except ValueError:
                raise ValueError(f"{pair!r}: {name} takes a number") from None
    return dataclasses.replace(SHIPPED_PHYSICS, **values)


def sweep() -> dict[str, Physics]:
    """The shipped physics, each of BOX2D_LIKE's changes alone, and all of them."""
    variants = {"shipped": SHIPPED_PHYSICS}
    for field in dataclasses.fields(Physics):
        value = getattr(BOX2D_LIKE, field.name)
        if value != getattr(SHIPPED_PHYSICS, field.name):
            variants[f"{field.name}={value:g}"] = dataclasses.replace(SHIPPED_PHYSICS,
                                                                      **{field.name: value})
    variants["box2d_like"] = BOX2D_LIKE
    return variants


def candidates(cache: ActionCache, tasks: dict, per_template: int, seed: int) -> dict:
    """{template: [(task id, action index)]}: up to ``per_template`` uniformly random valid pairs."""
    rng = np.random.default_rng(seed)
    by_template = defaultdict(list)
    for task_id in sorted(tasks):
        by_template[tasks[task_id].template_id].append(task_id)
    out = {}
    for template_id, ids in sorted(by_template.items()):
        pairs = [(t, int(i)) for t in ids for i in np.flatnonzero(cache.statuses_for(t) != INVALID)]
        picks = rng.choice(len(pairs), min(per_template, len(pairs)), replace=False)
        out[template_id] = [pairs[p] for p in picks]
    return out


def _ours(job) -> int:
    task_id, action, physics = job
    return int(simulate(load_tasks()[task_id], action, physics=physics).status)


def _box2d(job) -> int:
    task_id, action = job
    return int(box2d.simulate_status(load_tasks()[task_id], action)[0])


class Runner:
    """Both engines over a pool; Box2D's statuses are kept, as they do not depend on our physics."""

    def __init__(self, pool, cache: ActionCache):
        self.pool, self.cache, self.box2d = pool, cache, {}

    def action(self, index: int):
        return None if index == NO_BALL else self.cache.actions[index]

    def ours(self, pairs, physics: Physics, desc: str) -> list[int]:
        if physics == SHIPPED_PHYSICS and all(i != NO_BALL for _, i in pairs):
            return [int(self.cache.statuses_for(t)[i]) for t, i in pairs]  # the cache's statuses
        jobs = [(t, self.action(i), physics) for t, i in pairs]
        return list(tqdm(self.pool.imap(_ours, jobs, chunksize=16), total=len(jobs), desc=desc,
                         unit="sim", mininterval=1.0))

    def knife_edge(self, disagreeing, physics: Physics) -> list[bool]:
        """For each disagreeing (task id, action index, ours, Box2D's): does moving the ball 1 px
        (left, right, down or up) change the outcome in either engine? Such actions sit on an edge
        where no two engines can be expected to agree."""
        jobs, owners = [], []
        for k, (task_id, index, _, _) in enumerate(disagreeing):
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                moved = self.cache.actions[index] + np.array([dx, dy, 0]) / (SCENE_SIZE - 1)
                if ((moved >= 0) & (moved <= 1)).all():
                    jobs.append((task_id, moved))
                    owners.append(k)
        ours = self.pool.map(_ours, [(t, a, physics) for t, a in jobs], chunksize=16)
        theirs = self.pool.map(_box2d, jobs, chunksize=16)
        flips = [False] * len(disagreeing)
        for k, o, b in zip(owners, ours, theirs):
            _, _, mine, box = disagreeing[k]
            if o != INVALID and b != INVALID and (o != mine or b != box):
                flips[k] = True
        return flips

    def theirs(self, pairs) -> list[int]:
        missing = sorted({p for p in pairs if p not in self.box2d})
        jobs = [(t, self.action(i)) for t, i in missing]
        done = tqdm(self.pool.imap(_box2d, jobs, chunksize=16), total=len(jobs), desc="Box2D",
                    unit="sim", mininterval=1.0)
        self.box2d.update(zip(missing, done))
        return [self.box2d[p] for p in pairs]


def measure(runner: Runner, name: str, physics: Physics, pool_of: dict, no_action: list,
            per_template: int, random: int) -> dict:
    """One variant's rates, overall and per template, and its no-action disagreements."""
    rows = []  # (template, kind, ours, Box2D's)
    flat = [(template, pair) for template, pairs in pool_of.items() for pair in pairs]
    statuses = runner.ours([pair for _, pair in flat], physics, f"{name}: ours")
    by_template = defaultdict(list)
    for (template, pair), status in zip(flat, statuses):
        by_template[template].append((pair, status))
    picked = []  # (template, kind, pair, ours)
    for template, items in by_template.items():
        solving = [(p, s) for p, s in items if s == SOLVED][:per_template]
        failing = [(p, s) for p, s in items if s == NOT_SOLVED][:len(solving)]
        picked += [(template, "solving", p, s) for p, s in solving]
        picked += [(template, "failing", p, s) for p, s in failing]
        picked += [(template, "random", p, s) for p, s in items[:random]]
    if any(s == INVALID for *_, s in picked):
        raise SystemExit("an action valid in the cache is invalid here: the cache is stale")
    theirs = runner.theirs([p for _, _, p, _ in picked])
    rows += [(t, kind, s, b) for (t, kind, _, s), b in zip(picked, theirs)]
    disagreeing = [(p[0], p[1], s, b) for (_, kind, p, s), b in zip(picked, theirs)
                   if kind != "random" and s != b]
    tasks = load_tasks()
    no_action_pairs = [(t, NO_BALL) for t in no_action]
    ours_none = runner.ours(no_action_pairs, physics, f"{name}: no action")
    theirs_none = runner.theirs(no_action_pairs)
    rows += [(tasks[t].template_id, "no_action", o, b)
             for t, o, b in zip(no_action, ours_none, theirs_none)]
    summary = summarise(rows)
    summary["physics"] = dataclasses.asdict(physics)
    summary["free_fall_px"] = box2d.free_fall(FALL_STEPS, physics)["ours_px"]
    summary["no_action_disagreements"] = [{"task": t, "ours": o, "box2d": b} for t, o, b in
                                          zip(no_action, ours_none, theirs_none) if o != b]
    flips = runner.knife_edge(disagreeing, physics)
    summary["knife_edge_share"] = float(np.mean(flips)) if flips else None
    summary["disagreements"] = len(flips)
    return summary


def summarise(rows) -> dict:
    """(template, kind, ours, Box2D's) rows → the rates, overall and per template."""
    def rates(part):
        out = {}
        solving = [b for _, kind, _, b in part if kind == "solving"]
        failing = [b for _, kind, _, b in part if kind == "failing"]
        random = [o == b for _, kind, o, b in part if kind == "random"]
        no_action = [o == b for _, kind, o, b in part if kind == "no_action"]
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
    templates = sorted({row[0] for row in rows})
    return {"overall": rates(rows),
            "per_template": {t: rates([r for r in rows if r[0] == t]) for t in templates}}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-template", type=int, default=100,
                    help="solving actions per template, and as many failing")
    ap.add_argument("--random", type=int, default=100, help="random valid actions per template")
    ap.add_argument("--candidates", type=int, default=2000,
                    help="uniformly random valid pairs per template to draw the samples from")
    ap.add_argument("--no-action-tasks", type=int, default=0,
                    help="tasks to simulate with no ball (0: all)")
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--physics", default="shipped",
                       help="shipped, box2d_like or field=value,... of phyre_bench.world.Physics")
    which.add_argument("--sweep", action="store_true",
                       help="the shipped physics, each of BOX2D_LIKE's changes alone, all of them")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=mp.cpu_count())
    ap.add_argument("--out", default="bench/results/box2d_agreement.json")
    args = ap.parse_args(argv)
    if min(args.per_template, args.random, args.candidates, args.no_action_tasks) < 0 \
            or args.workers < 1:
        ap.error("counts must be >= 0 and --workers >= 1")
    try:
        variants = sweep() if args.sweep else {args.physics: parse_physics(args.physics)}
    except ValueError as err:
        ap.error(str(err))
    tasks, cache = load_tasks(), ActionCache.load(SHIPPED_CACHE)
    pool_of = candidates(cache, tasks, args.candidates, args.seed)
    no_action = sorted(tasks)
    if args.no_action_tasks:
        no_action = no_action[::max(len(no_action) // args.no_action_tasks, 1)][:args.no_action_tasks]
    start = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        runner = Runner(pool, cache)
        results = {name: measure(runner, name, physics, pool_of, no_action, args.per_template,
                                 args.random)
                   for name, physics in variants.items()}
    report = {"command": "python bench/box2d_agreement.py " + " ".join(
                  sys.argv[1:] if argv is None else argv),
              "git_revision": git_revision(), "seconds": time.perf_counter() - start,
              "settings": {k: vars(args)[k] for k in ("per_template", "random", "candidates",
                                                      "no_action_tasks", "seed")},
              "free_fall": box2d.free_fall(FALL_STEPS), "variants": results}
    print_tables(report)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    print("wrote", out)
    return report


KEYS = ("solved_recall", "fail_recall", "random_agreement", "no_action_agreement")
HEADER = "solved-recall % | fail-recall % | random agreement % | no-action agreement % |"


def _share(value) -> str:
    return "–" if value is None else f"{cut(100 * value, 0)} %"


def _cells(rates: dict) -> str:
    return " | ".join(cut(100 * rates[k], 1) if k in rates else "–" for k in KEYS) + " |"


def print_tables(report: dict) -> None:
    variants = report["variants"]
    if len(variants) > 1:
        print(f"| physics | {HEADER} solving sims | no-action differences | free fall (px) | "
              "knife edge |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name, result in variants.items():
            print(f"| {name} | {_cells(result['overall'])} {result['overall']['counts']['solving']} | "
                  f"{len(result['no_action_disagreements'])} | {cut(result['free_fall_px'], 3)} | "
                  f"{_share(result['knife_edge_share'])} |")
    else:
        (name, result), = variants.items()
        print(f"physics: {name}")
        print(f"| template | {HEADER} solving / failing / random / no-action sims |")
        print("|---|---|---|---|---|---|")
        for template, rates in [("all", result["overall"])] + list(result["per_template"].items()):
            counts = " / ".join(str(rates["counts"][k]) for k in ("solving", "failing", "random",
                                                                  "no_action"))
            print(f"| {template} | {_cells(rates)} {counts} |")
        print(f"no-action differences: {len(result['no_action_disagreements'])} tasks; free fall "
              f"in {FALL_STEPS} steps with this physics: {cut(result['free_fall_px'], 3)} px")
        print(f"knife edge: of the {result['disagreements']} solving and failing actions the engines "
              f"disagree on, a 1-px move of the ball changes the outcome in either engine for "
              f"{_share(result['knife_edge_share'])}")
    fall = report["free_fall"]
    print(f"free fall in {fall['steps']} steps: ours (shipped) {cut(fall['ours_px'], 3)} px, "
          f"Box2D {cut(fall['box2d_px'], 3)} px")


if __name__ == "__main__":
    main()
