"""What the logs' pictures for viewers cost: the same run with and without them.

  python bench/image_cost.py [--tasks-per-template 2] [--k 100] [--out bench/results/image_cost.json]

Beside each rollout whose predicted frames the log holds, the search node records a PNG of it and a
line naming it (``search_node/recording.py``: ``/search/rollout_image``, ``/search/rollout_info``).
This runs `make demo`'s oracle evaluation (simulator + touch, τ = 3, τ′ = 10, fold 0 of
``ball_within_template``) twice through the graph: with the search node's ``record_images`` on (the
default) and off. It prints the size of each rollouts.mcap and the search node's CPU seconds, and
the ratios between the two runs.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from phyre_bench.figures import cut  # noqa: E402
from phyre_bench.revision import git_revision  # noqa: E402
from phyre_ros.graph import DEFAULT_CONFIG, LaunchConfig, run_launch  # noqa: E402
from phyre_ros.offline import read_records  # noqa: E402


def run(work: Path, images: bool, tasks_per_template: int, k: int) -> dict:
    config = work / f"graph_{images}.yaml"
    text = DEFAULT_CONFIG.read_text()
    config.write_text(text.replace("  params:\n    simulator: sim",
                                   f"  params:\n    record_images: {str(images).lower()}\n"
                                   f"    simulator: sim", 1))
    result = run_launch(LaunchConfig(out=work / f"images_{images}", tasks_per_template=tasks_per_template,
                                     k=k, tau=3, graph_config=config))
    mcap = Path(result.mcap_path)
    return {"record_images": images, "mcap_bytes": mcap.stat().st_size,
            "rollouts": sum(1 for _ in read_records(mcap)),
            "pictures": sum(1 for r in read_records(mcap) if r.predicted.count),
            "search_cpu_s": result.node_cpu_s["search"], "seconds": result.seconds,
            "auccess": result.reports[10]["auccess"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks-per-template", type=int, default=2)
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "image_cost.json"))
    args = ap.parse_args()
    started = time.time()
    with tempfile.TemporaryDirectory(prefix="image_cost_") as tmp:
        rows = [run(Path(tmp), images, args.tasks_per_template, args.k) for images in (False, True)]
    without, with_ = rows
    assert without["auccess"] == with_["auccess"], "the pictures changed a result"
    print("| record_images | rollouts | pictures | rollouts.mcap | search node CPU | wall |\n"
          "|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['record_images']} | {row['rollouts']} | {row['pictures']} | "
              f"{cut(row['mcap_bytes'] / 1e6, 2)} MB | {cut(row['search_cpu_s'], 1)} s | "
              f"{int(row['seconds'])} s |")
    size = with_["mcap_bytes"] / without["mcap_bytes"]
    cpu = with_["search_cpu_s"] / without["search_cpu_s"]
    per_picture = (with_["mcap_bytes"] - without["mcap_bytes"]) / max(with_["pictures"], 1)
    print(f"with pictures: the log is {cut(size, 2)} × as large ({int(per_picture)} bytes per "
          f"picture), the search node uses {cut(cpu, 2)} × the CPU time")
    Path(args.out).write_text(json.dumps({
        "command": "python bench/image_cost.py " + " ".join(sys.argv[1:]),
        "git_revision": git_revision(), "seconds": time.time() - started, "runs": rows,
        "size_ratio": size, "search_cpu_ratio": cpu, "bytes_per_picture": per_picture}, indent=1))
    print(f"→ {args.out}")


if __name__ == "__main__":
    main()
