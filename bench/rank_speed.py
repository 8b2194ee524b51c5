"""Actions ranked per second by each agent, in-process and through the node graph, and what its
model makes of the machine.

  python bench/rank_speed.py [--tasks 4] [--k 1000] [--agents dqn,dec_joint,...] [--no-graph]
                             [--repeats 1]

For each agent, on the same test tasks of ball_within_template fold 0 (``--tasks`` of them, from
templates spread over the 25; 0: the whole fold) and the cache's first K actions:

* **in-process**: ``run_search`` with the library pipeline and a pool of all cores for simulation,
  recording every rollout to an MCAP log exactly as the search node does. Each run is a process
  of its own, as each graph run starts its nodes: a process that had ranked the same tasks before
  would rank them with its heap grown and torch's kernels chosen for each batch's shape;
* **graph**: ``phyre-ros launch`` on the same tasks (the rate excludes starting the graph, which
  the wall time includes); its AUCCESS must equal the in-process one. Each node's CPU time during
  the evaluation over its wall time shows where the graph's time goes (both cores busy = 2);
* **model alone**: one batch's rollout + score on prepared inputs, its FLOPs per action
  (``torch.utils.flop_counter``) and its GFLOP/s as a fraction of a 2048² float32 matmul measured in
  the same process (the machine's reference rate, taken before and after the agents).

It prints, per agent, the projected wall time of one full fold at the paper's protocol: every
valid action among the cache's first 1,000 on fold 0's 500 test tasks, at the graph's rate. The
machine is shared and noisy: read the ratios. ``--repeats N`` runs each agent N times in-process
and N times through the graph in pairs, in-process first in even pairs and graph first in odd
ones (so a machine that speeds up or slows down over the run favours neither side), and gives
each side's median rate and the median of the pairs' ratios (every rate is kept in the results).
In-process, every thread computes on ``--threads`` threads, as every node does: the run starts
again with the nodes' compute environment (``ros_glue.services.compute_environment``). Writes
bench/results/rank_speed.json.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from phyre_bench.batch import make_pool, simulate_many
from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.constants import INVALID, TASK_SET
from phyre_bench.figures import cut
from phyre_bench.folds import get_fold
from phyre_bench.processes import tree_cpu_seconds
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_learning.checkpoints import shipped_for
from phyre_learning.devices import matmul_gflops
from phyre_models import ModelSpec
from phyre_models.registry import context_resolution, scores_predicted_frames
from phyre_ros.graph import DEFAULT_CONFIG, LaunchConfig, run_launch
from ros_glue.services import compute_environment
from search_node.node import record_cdr, record_rollout
from search_node.pipeline import InProcessPipeline
from search_node.recording import McapRecorder
from search_node.search import SearchConfig, run_search, select_tasks

SETUP, FOLD, FULL_K = "ball_within_template", 0, 1000


@dataclass(frozen=True)
class Agent:
    fwd: str
    classifier: str
    tau: int
    tau_prime: int


# The shipped checkpoints of the task set this process reads (the demo's on the default set).
DEC_JOINT = f"checkpoints/{shipped_for('dec_joint_within_f0', TASK_SET).name}"
DQN = f"checkpoints/{shipped_for('dqn_within_f0', TASK_SET).name}"
AGENTS = {
    "dqn": Agent("static", f"dqn:{DQN}", 1, 0),
    "dec_joint": Agent(f"dec_joint:{DEC_JOINT}", f"conv3d_latent:{DEC_JOINT}", 1, 10),
    "oracle_touch": Agent("oracle", "touch", 3, 10),
    "oracle_conv3d_pixel": Agent("oracle", "conv3d_pixel:checkpoints/conv3d_pixel_within_f0.pt", 1, 10),
    "in_conv3d_pixel": Agent("in:checkpoints/in_within_f0.pt",
                             "conv3d_pixel:checkpoints/conv3d_pixel_within_f0.pt", 3, 10),
    "tx_conv3d_pixel": Agent("tx:checkpoints/tx_within_f0.pt",
                             "conv3d_pixel:checkpoints/conv3d_pixel_within_f0.pt", 3, 10),
}


def table(results: dict) -> str:
    """The README's table of one run's results (every figure cut, not rounded)."""
    lines = ["| agent | in-process actions/s | graph actions/s | graph/in-process time | "
             "model GFLOP/action | model share of matmul | full fold (min) |",
             "|---|---|---|---|---|---|---|"]
    for name, row in results["agents"].items():
        alone, graph = row["model_alone"], row.get("graph")
        share = f"{cut(100 * alone['fraction_of_matmul'])} %" if alone["fraction_of_matmul"] \
            else "–"
        lines.append(f"| {name} | {cut(row['in_process']['actions_per_s'])} | "
                     f"{cut(graph['actions_per_s'] if graph else float('nan'))} | "
                     f"{cut(row.get('graph_over_in_process_time', float('nan')), 2)} | "
                     f"{cut(alone['flops_per_action'] / 1e9, 3)} | {share} | "
                     f"{cut(row['projected_full_fold_min'], 1)} |")
    return "\n".join(lines)


def search_config(agent: Agent, k: int) -> SearchConfig:
    """The search config ``phyre-ros launch`` would give this agent's search node."""
    models = ModelSpec.parse(agent.fwd), ModelSpec.parse(agent.classifier)
    return SearchConfig(setup=SETUP, fold=FOLD, k=k, tau=agent.tau, tau_prime=agent.tau_prime,
                        fwd=agent.fwd, classifier=agent.classifier,
                        predicted_frames="all" if scores_predicted_frames(*models) else "sampled",
                        context_resolution=context_resolution(*models))


def in_process(agent: Agent, config: SearchConfig, cache, tasks, pool, log: Path) -> dict:
    """The search with the library pipeline, every rollout recorded as the search node does."""
    pipeline = InProcessPipeline(agent.fwd, agent.classifier, pool=pool)
    recorder = McapRecorder(log)

    def record(rollout):  # with the pictures the search node's record_images (default) adds
        record_rollout(recorder, rollout, record_cdr(rollout, config, pipeline.classifier.name),
                       images=True)
    cpu_before = tree_cpu_seconds(os.getpid())
    try:
        report = run_search(config, cache, pipeline, record=record, task_ids=tasks)
    finally:
        recorder.close()
    return {"actions_per_s": report["actions_scored_per_s"], "seconds": report["seconds"],
            "auccess": report["auccess"],
            # with the pool's workers; the graph's is the sum of its nodes' node_cpu_s
            "cpu_s": tree_cpu_seconds(os.getpid()) - cpu_before}


def in_fresh_process(name: str, k: int, tasks: list[str], threads: int, log: Path) -> dict:
    """``in_process`` for agent ``name`` in a new process, which loads the models and starts and
    warms its simulation pool before the search (as the graph's nodes do before an evaluation)."""
    context = multiprocessing.get_context("spawn")
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_in_process_run, args=(name, k, tasks, threads, log, send))
    process.start()
    send.close()
    try:
        result = receive.recv()
    except EOFError:
        result = None
    process.join()
    if not isinstance(result, dict):
        raise SystemExit(f"{name}: the in-process run failed (exit code {process.exitcode})"
                         + (f": {result}" if result else ""))
    return result


def _in_process_run(name, k, tasks, threads, log, send) -> None:
    torch.set_num_threads(threads)
    agent, cache, pool = AGENTS[name], ActionCache.load(SHIPPED_CACHE), make_pool()
    try:
        # The workers start (imports, the task set) before the search, as the simulator node's
        # do while the graph starts, which its rate excludes.
        simulate_many(tasks[0], cache.actions[:4 * (os.cpu_count() or 1)], pool=pool)
        send.send(in_process(agent, search_config(agent, k), cache, tasks, pool, log))
    except Exception as err:  # the parent reports it
        send.send(f"{type(err).__name__}: {err}")
        raise
    finally:
        pool.terminate()


def through_graph(agent: Agent, config: SearchConfig, tasks, out: Path,
                  graph_config: Path = DEFAULT_CONFIG) -> dict:
    launch = LaunchConfig(out=out, setup=SETUP, fold=FOLD, task_ids=tuple(tasks), k=config.k,
                          tau=agent.tau, tau_primes=(agent.tau_prime,),
                          fwd=ModelSpec.parse(agent.fwd), classifier=ModelSpec.parse(agent.classifier),
                          graph_config=graph_config)
    result = run_launch(launch)
    report = result.reports[agent.tau_prime]
    return {"actions_per_s": report["actions_scored_per_s"], "seconds": report["seconds"],
            "wall_s_with_startup": result.seconds, "auccess": report["auccess"],
            # Where the graph's time goes: each node's CPU seconds during the evaluation, over the
            # evaluation's wall time.
            "node_cpu_s": result.node_cpu_s,
            "node_busy": {n: cpu / report["seconds"] for n, cpu in result.node_cpu_s.items()}}


def model_alone(pipeline: InProcessPipeline, config: SearchConfig, cache, task_id: str,
                batch: int) -> dict:
    """One batch's rollout + score on prepared context frames: actions/s and FLOPs per action."""
    statuses = cache.statuses_for(task_id)[:config.k]
    actions = cache.actions[:config.k][statuses != INVALID][:batch]
    _, context, states = pipeline.simulate(task_id, actions, config.tau, states=True)
    states = {"states": states} if pipeline.reads_states else {}  # object models read them
    frames_for = None if config.predicted_frames == "all" else np.arange(0)
    lengths = [config.tau + config.tau_prime]

    def run():
        predicted, latents, _, _ = pipeline.rollout(task_id, actions, context, config.tau_prime,
                                                    frames_for, **states)
        pipeline.score(context, None if frames_for is not None else predicted, latents, actions,
                       lengths)

    run()  # warm-up
    counter = FlopCounterMode(display=False)
    with counter:
        run()
    times = []
    for _ in range(3):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    seconds = min(times)
    flops = counter.get_total_flops()
    return {"actions_per_s": len(actions) / seconds, "flops_per_action": flops / len(actions),
            "gflops_per_s": flops / seconds / 1e9, "batch": len(actions)}


def spread_tasks(count: int) -> list[str]:
    """``count`` test tasks of fold 0, one each from templates spread over the 25; 0: every test
    task of the fold (a full fold)."""
    firsts = select_tasks(SearchConfig(setup=SETUP, fold=FOLD, tasks_per_template=int(bool(count))),
                          list(load_tasks()))
    if not count:
        return firsts
    picks = np.linspace(0, len(firsts) - 1, count).round().astype(int)
    return [firsts[i] for i in sorted(set(picks))]


def full_fold_actions(cache) -> int:
    test = get_fold(SETUP, FOLD, list(load_tasks())).test
    return sum(int((cache.statuses_for(t)[:FULL_K] != INVALID).sum()) for t in test)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", type=int, default=4,
                    help="test tasks (from spread templates, at most 25); 0: all of fold 0's")
    ap.add_argument("--k", type=int, default=FULL_K)
    ap.add_argument("--agents", default=",".join(AGENTS))
    ap.add_argument("--no-graph", action="store_true", help="in-process and model-alone only")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads in-process (the graph's nodes run with one each)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="pairs of in-process and graph runs per agent (ratio: the pairs' median)")
    ap.add_argument("--out", default="bench/results/rank_speed.json")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    if args.tasks < 0:
        ap.error("--tasks must be 0 (a full fold) or more")
    names = args.agents.split(",")
    unknown = [n for n in names if n not in AGENTS]
    if unknown:
        ap.error(f"unknown agents {unknown}; known: {', '.join(AGENTS)}")
    environment = compute_environment(args.threads)
    if any(os.environ.get(k) != v for k, v in environment.items()):
        # Start again with the heap settings and threads every node starts with (glibc reads the
        # first before any thread exists; OpenMP gives a thread started later its default of one
        # thread per core, not torch.set_num_threads'), so in-process and graph compute alike.
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, **environment})
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    torch.set_num_threads(args.threads)
    cache = ActionCache.load(SHIPPED_CACHE)
    tasks = spread_tasks(args.tasks)
    full = full_fold_actions(cache)
    results = {"command": "python " + " ".join(sys.argv), "git_revision": git_revision(),
               "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(),
               "compute_environment": environment,
               "tasks": tasks, "k": args.k, "full_fold_actions": full,
               "matmul_gflops_before": matmul_gflops(), "agents": {}}
    pool = make_pool()  # the model-alone runs' context frames
    work = Path(tempfile.mkdtemp(prefix="rank_speed_"))
    try:
        for name in names:
            agent = AGENTS[name]
            config = search_config(agent, args.k)
            row = {"agent": asdict(agent), "predicted_frames": config.predicted_frames,
                   "model_alone": model_alone(InProcessPipeline(agent.fwd, agent.classifier,
                                                                pool=pool),
                                              config, cache, tasks[0], config.batch)}
            runs = {"in_process": [], "graph": []}
            for repeat in range(args.repeats):
                graph_first = repeat % 2 == 1 and not args.no_graph
                if graph_first:
                    runs["graph"].append(through_graph(agent, config, tasks,
                                                       work / f"{name}_{repeat}"))
                run = in_fresh_process(name, args.k, tasks, args.threads,
                                       work / f"{name}_{repeat}.mcap")
                runs["in_process"].append(run)
                if not args.no_graph and not graph_first:
                    runs["graph"].append(through_graph(agent, config, tasks,
                                                       work / f"{name}_{repeat}"))
                if not args.no_graph and runs["graph"][-1]["auccess"] != run["auccess"]:
                    raise SystemExit(f"{name}: graph and in-process AUCCESS differ")
            for side, side_runs in runs.items():
                if side_runs:  # the run of the median rate (the lower middle one of an even count)
                    row[side] = sorted(side_runs, key=lambda r: r["actions_per_s"])[
                        (len(side_runs) - 1) // 2]
                    row[f"{side}_actions_per_s_runs"] = [r["actions_per_s"] for r in side_runs]
            if not args.no_graph:
                # Each pair's runs are next to each other in time: their ratio sees the least drift.
                pairs = [i["actions_per_s"] / g["actions_per_s"]
                         for i, g in zip(runs["in_process"], runs["graph"])]
                row["graph_over_in_process_time_pairs"] = pairs
                row["graph_over_in_process_time"] = float(np.median(pairs))
                row["graph_over_in_process_time_of_medians"] = (
                    row["in_process"]["actions_per_s"] / row["graph"]["actions_per_s"])
                # The CPU time each side took for the same work (both keep the cores busy, so
                # it is the time ratio less the idle cores'), per pair
                row["graph_over_in_process_cpu_pairs"] = [
                    sum(g["node_cpu_s"].values()) / i["cpu_s"]
                    for i, g in zip(runs["in_process"], runs["graph"])]
                row["graph_over_in_process_cpu"] = float(
                    np.median(row["graph_over_in_process_cpu_pairs"]))
            rate = row.get("graph", row["in_process"])["actions_per_s"]
            row["projected_full_fold_min"] = full / rate / 60
            results["agents"][name] = row
            print(summary_line(name, row), flush=True)
    finally:
        pool.terminate()
    results["matmul_gflops_after"] = matmul_gflops()
    peak = (results["matmul_gflops_before"] + results["matmul_gflops_after"]) / 2
    results["matmul_gflops"] = peak
    for row in results["agents"].values():
        alone = row["model_alone"]
        alone["fraction_of_matmul"] = alone["gflops_per_s"] / peak if alone["flops_per_action"] \
            else None
    print(f"\nsame-run matmul: {cut(peak, 1)} GFLOP/s (before "
          f"{cut(results['matmul_gflops_before'], 1)}, after {cut(results['matmul_gflops_after'], 1)});"
          f" full fold: {full} actions")
    print(table(results))
    print("\nCPU time of each node during the graph's evaluation over its wall time (2 cores = 2.00):")
    for name, row in results["agents"].items():
        if "graph" in row:
            busy = row["graph"]["node_busy"]
            print(f"  {name}: " + ", ".join(f"{n} {cut(b, 2)}" for n, b in sorted(busy.items()))
                  + f"; all nodes {cut(sum(busy.values()), 2)}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"→ {out}")


def summary_line(name: str, row: dict) -> str:
    graph = row.get("graph")
    return (f"{name}: in-process {cut(row['in_process']['actions_per_s'])} actions/s"
            + (f", graph {cut(graph['actions_per_s'])} actions/s" if graph else "")
            + f", model alone {cut(row['model_alone']['actions_per_s'])} actions/s at "
              f"{cut(row['model_alone']['gflops_per_s'], 1)} GFLOP/s; full fold "
              f"{cut(row['projected_full_fold_min'], 1)} min"
            + (f"\n  graph/in-process time, each pair: "
               f"{', '.join(cut(r, 2) for r in row['graph_over_in_process_time_pairs'])} "
               f"(median {cut(row['graph_over_in_process_time'], 2)}); CPU time: "
               f"{', '.join(cut(r, 2) for r in row['graph_over_in_process_cpu_pairs'])} "
               f"(median {cut(row['graph_over_in_process_cpu'], 2)})" if graph else ""))


if __name__ == "__main__":
    main()
