"""Actions ranked per second through the node graph at several batch sizes (actions per service
call), and whether the scores stay the same.

  python bench/batch_size.py [--agents dqn,oracle_touch] [--batches 50,100,200] [--tasks-per-template 2]
                             [--repeats 2]

Each agent of ``bench/rank_speed.py`` runs ``phyre-ros launch`` on the same test tasks of
ball_within_template fold 0 (``--tasks-per-template`` per template) with the cache's first 1,000
actions, once per batch size and round, the sizes in turn within a round, so the machine's drift
falls on all of them alike. Every call costs each node a fixed amount (messages, executor,
recording) that a larger batch shares among more actions; the model's own cost per action may
grow or shrink with the batch. Each node's CPU seconds say where the difference lies. Learned
models' kernels sum in another order at another batch size, so the scores of their rollouts are
compared with the first size's, rollout by rollout. Writes bench/results/batch_size.json.
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rank_speed import AGENTS, FULL_K, search_config, through_graph  # noqa: E402

from phyre_bench.figures import cut  # noqa: E402
from phyre_bench.revision import git_revision  # noqa: E402
from phyre_bench.taskset import load_tasks  # noqa: E402
from phyre_ros.graph import DEFAULT_CONFIG  # noqa: E402
from phyre_ros.offline import read_records  # noqa: E402
from search_node.search import SearchConfig, select_tasks  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "batch_size.json"


def graph_config(batch: int, directory: Path) -> Path:
    """The default graph config with the search's ``batch`` set."""
    config = yaml.safe_load(Path(DEFAULT_CONFIG).read_text())
    config["search"]["params"]["batch"] = batch
    path = directory / f"graph_batch_{batch}.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def scores_of(log: Path) -> dict:
    """(task, action) → score of every rollout in a run's log."""
    return {(r.task_id, tuple(np.float32(r.action).tolist())): r.score for r in read_records(log)}


def compare(scores: dict, reference: dict) -> dict:
    if scores.keys() != reference.keys():
        raise RuntimeError(f"the runs ranked different rollouts ({len(scores)} against "
                           f"{len(reference)})")
    differ = [abs(scores[k] - reference[k]) for k in scores if scores[k] != reference[k]]
    return {"rollouts": len(scores), "scores_differing": len(differ),
            "largest_difference": max(differ, default=0.0)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agents", default="dqn,oracle_touch,dec_joint")
    parser.add_argument("--batches", default="50,100,200")
    parser.add_argument("--tasks-per-template", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    agents = args.agents.split(",")
    unknown = [a for a in agents if a not in AGENTS]
    if unknown:
        parser.error(f"unknown agents {unknown}; choose from {', '.join(AGENTS)}")
    try:
        batches = [int(b) for b in args.batches.split(",")]
    except ValueError:
        parser.error(f"--batches takes whole numbers separated by commas, not {args.batches!r}")
    if min(batches) < 1:
        parser.error("every batch size must be at least 1")
    tasks = tuple(select_tasks(SearchConfig(tasks_per_template=args.tasks_per_template),
                               list(load_tasks())))
    results = {"command": "python bench/batch_size.py " + " ".join(sys.argv[1:]),
               "git_revision": git_revision(), "tasks": len(tasks), "k": FULL_K, "agents": {}}
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        for name in agents:
            agent = AGENTS[name]
            runs = {b: [] for b in batches}
            reference = None
            for round_ in range(args.repeats):
                for batch in batches:
                    out = work / f"{name}_{batch}_{round_}"
                    row = through_graph(agent, search_config(agent, FULL_K), tasks, out,
                                        graph_config(batch, work))
                    scores = scores_of(out / "rollouts.mcap")
                    reference = reference or scores
                    runs[batch].append({**row, "scores_against_first": compare(scores, reference)})
                    print(f"{name} batch {batch} round {round_}: "
                          f"{cut(row['actions_per_s'], 0)} actions/s, AUCCESS "
                          f"{cut(100 * row['auccess'], 2)}, node CPU "
                          f"{ {n: cut(c, 1) for n, c in row['node_cpu_s'].items()} }", flush=True)
                    shutil.rmtree(out)  # its numbers are read; the logs are large
            medians = {b: statistics.median(r["actions_per_s"] for r in runs[b]) for b in batches}
            results["agents"][name] = {
                "agent": asdict(agent), "runs": {str(b): runs[b] for b in batches},
                "median_actions_per_s": {str(b): medians[b] for b in batches},
                "over_first_batch": {str(b): medians[b] / medians[batches[0]] for b in batches}}
            print(f"{name}: " + ", ".join(f"batch {b} {cut(medians[b] / medians[batches[0]], 2)} ×"
                                          for b in batches), flush=True)
    RESULTS.write_text(json.dumps(results, indent=1))
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
