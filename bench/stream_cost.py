"""What the simulator's stream costs an evaluation: the same ``phyre-ros launch`` with the sim
node's ``stream_every`` at 0 (off) and at 1 (one rollout per task, the default), back to back.

  python bench/stream_cost.py [--repeats 2] [--tasks-per-template 2] [--k 100] [--fwd F --classifier C]

First, in one process and without the graph's noise, the sim node's own CPU time per streamed
rollout: the same ``~/simulate`` calls (50 actions of 50 tasks, 3 context frames at 256 px, as the
oracle + touch search asks) with streaming off and on, each followed by its publication. Then each
repeat runs off and on, on the same tasks (fold 0 of ball_within_template) and prints the
evaluation's wall time (the graph's start excluded), its actions/s and the sim node's CPU seconds,
then the on/off ratios of the summed times. The order alternates (off, on, then on, off, …), so a
load that drifts over the runs does not favour one side. Nobody subscribes to the topics: this
is the cost of an evaluation nobody watches. The machine is shared and noisy: run it twice.
Writes bench/results/stream_cost.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
import yaml
from rclpy.parameter import Parameter

from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.constants import INVALID
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_models import ModelSpec
from phyre_msgs.srv import Simulate
from phyre_ros.graph import DEFAULT_CONFIG, LaunchConfig, run_launch
from phyre_sim_node.node import SimNode


def graph_config(stream_every: int, directory: Path) -> Path:
    """The default graph config with the sim node's ``stream_every`` set."""
    config = yaml.safe_load(DEFAULT_CONFIG.read_text())
    config["sim"].setdefault("params", {})["stream_every"] = stream_every
    path = directory / f"graph_stream_{stream_every}.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def node_cpu_ms(tasks: int = 50, batch: int = 50, frames: int = 3, rounds: int = 3) -> dict:
    """CPU ms of one ``~/simulate`` call, streaming off and on (the publication included, run
    right after each call instead of in the node's own callback), in alternating rounds."""
    cache = ActionCache.load(SHIPPED_CACHE)
    requests = []
    for task_id in sorted(load_tasks())[::len(load_tasks()) // tasks][:tasks]:
        valid = cache.actions[cache.statuses_for(task_id) != INVALID][:batch]
        requests.append(Simulate.Request(task_id=task_id, frames=frames, frames_only=True,
                                         actions=valid.astype(np.float32).ravel().tolist()))
    rclpy.init(args=["--ros-args", "-p", "workers:=1"])
    node = SimNode()
    try:
        cpu = {0: 0.0, 1: 0.0}
        for round_, stream_every in enumerate([1] + [0, 1, 1, 0] * ((rounds + 1) // 2)):
            node.set_parameters([Parameter("stream_every", Parameter.Type.INTEGER, stream_every)])
            start = time.process_time()
            for request in requests:
                node.on_simulate(request, Simulate.Response())
                node._publish_streamed()
            if round_:  # the first round warms up (first messages, type support)
                cpu[stream_every] += time.process_time() - start
    finally:
        node.destroy_node()
        rclpy.shutdown()
    calls = len(requests) * 2 * ((rounds + 1) // 2)
    off, on = 1e3 * cpu[0] / calls, 1e3 * cpu[1] / calls
    return {"call_ms_off": off, "call_ms_on": on, "per_streamed_rollout_ms": on - off}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=2, help="off/on pairs")
    ap.add_argument("--tasks-per-template", type=int, default=2)
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--tau", type=int, default=3)
    ap.add_argument("--tau-prime", type=int, default=10)
    ap.add_argument("--fwd", help="NAME[:CHECKPOINT] (default: the graph's oracle)")
    ap.add_argument("--classifier", help="NAME[:CHECKPOINT] (default: the graph's touch)")
    ap.add_argument("--out", default="bench/results/stream_cost.json")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    alone = node_cpu_ms()
    print(f"sim node alone: {alone['call_ms_off']:.1f} CPU ms per call off, "
          f"{alone['call_ms_on']:.1f} on: {alone['per_streamed_rollout_ms']:.2f} ms per streamed "
          f"rollout", flush=True)
    work = Path(tempfile.mkdtemp(prefix="stream_cost_"))
    runs = []
    for repeat in range(args.repeats):
        for stream_every in (0, 1) if repeat % 2 == 0 else (1, 0):
            launch = LaunchConfig(out=work / f"run_{repeat}_{stream_every}",
                                  tasks_per_template=args.tasks_per_template, k=args.k,
                                  tau=args.tau, tau_primes=(args.tau_prime,),
                                  fwd=ModelSpec.parse(args.fwd) if args.fwd else None,
                                  classifier=ModelSpec.parse(args.classifier) if args.classifier
                                  else None,
                                  graph_config=graph_config(stream_every, work))
            result = run_launch(launch)
            report = result.reports[args.tau_prime]
            run = {"repeat": repeat, "stream_every": stream_every, "seconds": report["seconds"],
                   "actions_per_s": report["actions_scored_per_s"],
                   "sim_cpu_s": result.node_cpu_s.get("sim", float("nan")),
                   "auccess": report["auccess"]}
            runs.append(run)
            print(f"repeat {repeat} stream_every={stream_every}: {run['seconds']:.2f} s, "
                  f"{run['actions_per_s']:.1f} actions/s, sim CPU {run['sim_cpu_s']:.2f} s",
                  flush=True)
    if len({r["auccess"] for r in runs}) != 1:
        raise SystemExit("AUCCESS differs between runs: streaming changed the evaluation")

    def total(key, stream_every):
        return sum(r[key] for r in runs if r["stream_every"] == stream_every)
    ratios = {"wall_on_over_off": total("seconds", 1) / total("seconds", 0),
              "sim_cpu_on_over_off": total("sim_cpu_s", 1) / total("sim_cpu_s", 0),
              "per_repeat_wall_on_over_off": [
                  next(r["seconds"] for r in runs if r["repeat"] == repeat and r["stream_every"])
                  / next(r["seconds"] for r in runs if r["repeat"] == repeat
                         and not r["stream_every"]) for repeat in range(args.repeats)]}
    print(f"on/off: wall time {ratios['wall_on_over_off']:.3f} (per repeat "
          + ", ".join(f"{r:.3f}" for r in ratios["per_repeat_wall_on_over_off"])
          + f"), sim node CPU {ratios['sim_cpu_on_over_off']:.3f}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"command": "python " + " ".join(sys.argv),
                               "git_revision": git_revision(), "cpu_count": os.cpu_count(),
                               "sim_node_alone": alone, "runs": runs, **ratios}, indent=1))
    print(f"→ {out}")


if __name__ == "__main__":
    main()
