"""PHYRE's published within-template MEM (2.4 ± 0.3), reproduced with its indexing slip on our cache.

  python bench/mem_slip.py [--folds 0-9] [--out bench/results/mem_slip.json]

PHYRE's MemoizeAgent, in the within-template setups, builds one Evaluator over all test tasks, then
scores one template at a time, and logs each task's attempts under the task's position *within its
template* (0 … 19) instead of its position in the whole list
(``../shared/reference/phyre-python-api.md`` §12). Only the first template's tasks sit at those
positions, so only they receive attempts; every later template's attempts land on slots that hold
100 already and are dropped. The AUCCESS is still divided by all 500 tasks. This runs that loop,
literally, through ``phyre_ros.phyre_api`` (PHYRE's Evaluator) with our MEM ranking
(``phyre_bench.baselines.mem_rankings``) on the task set's cache, next to the intended algorithm
(``phyre-ros eval --agent mem``), fold by fold.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import phyre_ros.phyre_api as phyre  # noqa: E402
from phyre_bench.baselines import EvalConfig, fold_attempts, mem_rankings  # noqa: E402
from phyre_bench.cache import ActionCache  # noqa: E402
from phyre_bench.constants import TASK_SET  # noqa: E402
from phyre_bench.figures import cut  # noqa: E402
from phyre_bench.folds import get_fold, parse_folds  # noqa: E402
from phyre_bench.metrics import auccess  # noqa: E402
from phyre_bench.revision import git_revision  # noqa: E402

SETUP = "ball_within_template"


def with_the_slip(cache: ActionCache, seed: int) -> float:
    """PHYRE's template-aware MEM loop, indexing slip included."""
    fold = get_fold(SETUP, seed, cache.task_ids)
    test = tuple(sorted(fold.test))
    ranking_for = mem_rankings(EvalConfig("mem", SETUP, [seed]), cache, fold.train_dev, test)
    evaluator = phyre.Evaluator(test)
    for template in sorted({t.split(":")[0] for t in test}):
        ids = [t for t in test if t.startswith(template + ":")]
        for position, task_id in enumerate(ids):  # the slip: a position within the template
            statuses = cache.statuses_for(task_id)
            for index in ranking_for(task_id):
                if evaluator.get_attempts_for_task(position) >= phyre.MAX_TEST_ATTEMPTS:
                    break
                evaluator.maybe_log_attempt(position, int(statuses[index]))
    return 100 * evaluator.get_auccess()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folds", default="0-9")
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "mem_slip.json"))
    args = ap.parse_args()
    started = time.time()
    cache = ActionCache.load()
    rows = []
    for seed in parse_folds(args.folds):
        intended = fold_attempts(EvalConfig("mem", SETUP, [seed]), cache, seed)
        rows.append({"fold": seed, "with_the_slip": with_the_slip(cache, seed),
                     "intended": 100 * auccess(list(intended.values()))})
    slip = np.array([r["with_the_slip"] for r in rows])
    intended = np.array([r["intended"] for r in rows])
    print(f"within-template MEM AUCCESS ×100 on the {TASK_SET} task set, {len(rows)} folds:")
    print(f"- with PHYRE's indexing slip: {cut(slip.mean(), 1)} ± {cut(slip.std(), 1)} "
          f"(PHYRE's published MEM: 2.4 ± 0.3)")
    print(f"- as intended (phyre-ros eval --agent mem): {cut(intended.mean(), 1)} ± "
          f"{cut(intended.std(), 1)}")
    Path(args.out).write_text(json.dumps({
        "command": "python bench/mem_slip.py " + " ".join(sys.argv[1:]), "task_set": TASK_SET,
        "git_revision": git_revision(), "seconds": time.time() - started, "folds": rows,
        "with_the_slip_mean": slip.mean(), "with_the_slip_std": slip.std(),
        "intended_mean": intended.mean(), "intended_std": intended.std()}, indent=1))
    print(f"→ {args.out}")


if __name__ == "__main__":
    main()
