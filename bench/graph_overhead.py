"""What the ROS graph costs over calling the same pipeline in-process with the same batches.

Runs one evaluation (oracle + touch) both ways on the same tasks and writes
bench/results/graph_overhead.json: wall times, their ratio, and actions scored per second.
  python bench/graph_overhead.py [--tasks-per-template 2] [--k 100] [--tau 3] [--tau-prime 10]
"""
import argparse
import json
import time
from pathlib import Path

from phyre_bench.batch import make_pool
from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.revision import git_revision
from phyre_ros.graph import DEFAULT_CONFIG, Graph
from phyre_ros.launch import load_graph_config
from search_node.pipeline import InProcessPipeline
from search_node.search import SearchConfig, run_search


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks-per-template", type=int, default=2)
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--tau", type=int, default=3)
    ap.add_argument("--tau-prime", type=int, default=10)
    ap.add_argument("--out", default="bench/results/graph_overhead.json")
    args = ap.parse_args()
    cache = ActionCache.load(SHIPPED_CACHE)
    config = SearchConfig(tasks_per_template=args.tasks_per_template, k=args.k, tau=args.tau,
                          tau_prime=args.tau_prime, batch=50)
    pool = make_pool()
    start = time.perf_counter()
    local = run_search(config, cache, InProcessPipeline("oracle", "touch", pool=pool))
    in_process = time.perf_counter() - start
    pool.terminate()

    from domain_coordinator import domain_id

    from phyre_msgs.action import Evaluate
    out = Path("/tmp/phyre_graph_overhead")
    specs = load_graph_config(DEFAULT_CONFIG)
    goal = Evaluate.Goal(setup=config.setup, fold=config.fold,
                         tasks_per_template=config.tasks_per_template, k=config.k, tau=config.tau,
                         tau_prime=config.tau_prime, out_dir=str(out))
    with domain_id() as domain, Graph(out, specs, domain) as graph:
        start = time.perf_counter()
        result = graph.evaluate(goal)
        through_graph = time.perf_counter() - start
    assert abs(result.auccess - local["auccess"]) < 1e-12, "graph and in-process disagree"
    actions = local["actions_scored_per_s"] * local["seconds"]
    summary = {
        "command": f"python bench/graph_overhead.py --tasks-per-template {args.tasks_per_template} "
                   f"--k {args.k} --tau {args.tau} --tau-prime {args.tau_prime}",
        "git_revision": git_revision(), "tasks": local["num_tasks"], "actions_scored": actions,
        "in_process_s": in_process, "graph_s": through_graph, "ratio": through_graph / in_process,
        "in_process_actions_per_s": actions / in_process, "graph_actions_per_s": actions / through_graph,
        "auccess": local["auccess"], "optimal_auccess": local["optimal_auccess"]}
    print(json.dumps(summary, indent=1))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
