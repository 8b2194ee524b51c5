"""Per-template random-action solve rates on our tasks next to PHYRE's (spec §4.3).

Solve rate of a task = SOLVED / valid among the action cache's actions; invalid share = INVALID / all;
best-action share = the largest share of a template's tasks that one cached action solves (what the
diversity filter bounds, and what MEM exploits).
Prints a Markdown table and writes bench/results/solve_rates.json.
  python bench/solve_rates.py [--cache data/tasksets/spec/action_cache_1000.npz]
"""
import argparse
import json
from pathlib import Path

import numpy as np

from phyre_bench.cache import SHIPPED_CACHE, ActionCache

# PHYRE's per-template medians over its 100 selected tasks (solve rate, invalid share), spec §4.3.
PHYRE_MEDIANS = {
    "00000": (0.089, 0.08), "00001": (0.043, 0.14), "00002": (0.037, 0.11), "00003": (0.035, 0.10),
    "00004": (0.021, 0.33), "00005": (0.015, 0.21), "00006": (0.012, 0.36), "00007": (0.0081, 0.22),
    "00008": (0.0094, 0.32), "00009": (0.0052, 0.34), "00010": (0.0052, 0.28),
    "00011": (0.0040, 0.21), "00012": (0.0064, 0.44), "00013": (0.0062, 0.50),
    "00014": (0.0033, 0.24), "00015": (0.0025, 0.11), "00016": (0.0040, 0.40),
    "00017": (0.0032, 0.31), "00018": (0.0026, 0.23), "00019": (0.0011, 0.11),
    "00020": (0.0019, 0.51), "00021": (0.0011, 0.38), "00022": (0.0007, 0.26),
    "00023": (0.0008, 0.27), "00024": (0.0004, 0.29),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", default=str(SHIPPED_CACHE))
    ap.add_argument("--out", default="bench/results/solve_rates.json")
    args = ap.parse_args()
    cache = ActionCache.load(args.cache)
    rows = {}
    for template_id in sorted({t.split(":")[0] for t in cache.task_ids}):
        idx = [i for i, t in enumerate(cache.task_ids) if t.startswith(template_id + ":")]
        s = cache.statuses[idx]
        valid = (s != 0).sum(axis=1)
        rate = (s == 1).sum(axis=1) / np.maximum(valid, 1)
        rows[template_id] = {"tasks": len(idx), "median_solve_rate": float(np.median(rate)),
                             "min": float(rate.min()), "max": float(rate.max()),
                             "median_invalid_share": float(np.median(1 - valid / s.shape[1])),
                             "best_action_share": float((s == 1).mean(axis=0).max()),
                             "phyre_median_solve_rate": PHYRE_MEDIANS[template_id][0],
                             "phyre_median_invalid_share": PHYRE_MEDIANS[template_id][1]}
    print(f"Random-action solve rates over the first {cache.num_actions} cached actions "
          f"(`python bench/solve_rates.py`), {len(cache.task_ids)} tasks:\n")
    print("| template | ours: median | min | max | PHYRE median | ours: invalid share | PHYRE "
          "| best-action share |")
    print("|---|---|---|---|---|---|---|---|")
    for t, r in rows.items():
        print(f"| {t} | {r['median_solve_rate']:.4f} | {r['min']:.4f} | {r['max']:.4f} "
              f"| {r['phyre_median_solve_rate']:.4f} | {r['median_invalid_share']:.2f} "
              f"| {r['phyre_median_invalid_share']:.2f} | {r['best_action_share']:.2f} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"cache": args.cache, "actions": cache.num_actions,
                               "templates": rows}, indent=1))


if __name__ == "__main__":
    main()
