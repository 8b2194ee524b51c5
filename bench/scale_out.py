"""Does the search's distribution of batches scale with replicas? And what crosses the network?

  python bench/scale_out.py [--replicas 1,2,4,8] [--delay 2.0] [--rounds 4] [--fwd static]
                            [--out bench/results/scale_out.json]

**Throughput.** This machine has 2 cores, so replicas that compute would only share them. The
forward-model replicas here are ``--fwd`` (default ``static``, which holds the last context frame,
the least a model can compute) with ``--fwd-delay``: each answers a batch ``--delay`` s late, as a
model on a remote accelerator would, using no CPU while it waits. With ``--fwd oracle`` the
replicas simulate every rollout on this machine's cores first, and the run prints how busy the
cores were (``cores_busy``: near 1, they set the pace). For each N, one
``phyre-ros serve --nodes sim,classifier`` and N ``serve --nodes fwd --fwd-delay D`` run in one
private ROS domain, and ``phyre-ros launch --replicas fwd=N`` ranks K = 100 cached actions on enough
of fold 0's test tasks that each replica serves about ``--rounds`` × 2 batches. Throughput is the
slope of rollouts recorded against time over the middle 80 % of the log (the graph's start, the
wait for replicas and the first and last batches are outside it); each N's efficiency is its
throughput over N × that of N = 1 (the target is ≥ 0.9).

**Bytes per action.** Where network namespaces can be made (``tests/netns.py``), the search runs on
one "host" and one serve of all three kinds on another, joined by a bridge; the bytes that cross the
search host's interface during the run (both ways, DDS discovery and acknowledgements included),
over the actions ranked, are the network cost of an action, for the oracle with ``touch`` and for
the shipped Dec[Joint] with its Conv3D-Latent.

**The study's wall time.** From those measurements and ``bench/results/rank_speed.json`` (graph
actions per second of each agent on this machine kind), the wall time of the 10-fold study at the
paper's protocol is modelled for N hosts of this kind and N GPU hosts; the assumptions are printed
and written with the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from phyre_bench.constants import TASK_SET  # noqa: E402
from phyre_bench.figures import cut  # noqa: E402
from phyre_bench.revision import git_revision  # noqa: E402
from phyre_bench.taskset import load_tasks  # noqa: E402
from phyre_learning.checkpoints import shipped_for  # noqa: E402
from phyre_models import ModelSpec  # noqa: E402
from phyre_ros.graph import LaunchConfig, private_domain, run_launch  # noqa: E402
from phyre_ros.offline import read_records  # noqa: E402
from phyre_ros.serve import ServeProcess  # noqa: E402
from search_node.recording import read_messages  # noqa: E402
from search_node.search import SearchConfig, select_tasks  # noqa: E402

K = 100
BATCHES_PER_TASK = 1.0  # K = 100 cached actions hold ~73 valid ones: one batch of the search's 100
DEMO_CHECKPOINT = shipped_for("dec_joint_within_f0", TASK_SET)
# The paper's protocol (seed paper, §4): two setups × 10 folds × 500 test tasks, K = 1,000 cached
# actions each; one within-template fold holds 367,798 valid ones (README, issue 13).
STUDY_ACTIONS = 2 * 10 * 367_798


def test_tasks(count: int) -> tuple:
    return tuple(select_tasks(SearchConfig(tasks_per_template=0), list(load_tasks()))[:count])


def throughput(mcap: str) -> tuple[float, int]:
    """(rollouts per second, rollouts): the slope of the rollouts recorded against time over the
    middle 80 % of the log. Rollouts are recorded a batch at a time, so counting from the first
    record to the last would credit a whole first batch to no time at all."""
    times = np.sort([t for _, _, _, t in read_messages(Path(mcap), "/search/rollouts")]) / 1e9
    low, high = int(0.1 * len(times)), int(0.9 * len(times))
    slope = np.polyfit(times[low:high] - times[low], np.arange(low, high), 1)[0]
    return float(slope), len(times)


def cpu_seconds() -> tuple[float, float]:
    """(busy, all) CPU seconds of this machine since boot, from /proc/stat's first line."""
    ticks = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = ticks[3] + ticks[4]  # idle and iowait
    hz = os.sysconf("SC_CLK_TCK")
    return (sum(ticks) - idle) / hz, sum(ticks) / hz


def run_replicas(n: int, delay: float, rounds: int, fwd: str, work: Path) -> dict:
    tasks = test_tasks(max(4, round(2 * n * rounds / BATCHES_PER_TASK)))
    with private_domain() as domain:
        serves = [ServeProcess(domain, ["--nodes", "sim,classifier"], work / f"n{n}_base")]
        serves += [ServeProcess(domain, ["--nodes", "fwd", "--fwd", fwd, "--fwd-delay", str(delay)],
                                work / f"n{n}_fwd{i}") for i in range(n)]
        try:
            for serve in serves:
                serve.wait_ready()
            busy_before, all_before = cpu_seconds()
            result = run_launch(LaunchConfig(out=work / f"n{n}", task_ids=tasks, k=K,
                                             fwd=ModelSpec.parse(fwd), replicas=f"fwd={n}",
                                             domain=domain))
            busy_after, all_after = cpu_seconds()
        finally:
            for serve in serves:
                serve.stop()
    rate, rollouts = throughput(result.mcap_path)
    served = {}
    for record in read_records(result.mcap_path):
        served[record.forward_model_node] = served.get(record.forward_model_node, 0) + 1
    # The share of the machine's cores busy during the run (every process on it, the replicas'
    # included): near 1 the cores, not the distribution, set the pace.
    return {"replicas": n, "tasks": len(tasks), "rollouts": rollouts, "rollouts_per_s": rate,
            "ideal_rollouts_per_s": n * 2 * 50 / delay, "rollouts_per_replica": served,
            "cores_busy": (busy_after - busy_before) / (all_after - all_before)}


def bytes_per_action(work: Path, agent: str, launch_models: list[str], serve_models: list[str],
                     tasks: int) -> dict:
    """Bytes through the search host's interface during a run, per action ranked."""
    sys.path.insert(0, str(REPO / "tests"))
    from netns import hosts, unavailable
    reason = unavailable()
    if reason:
        return {"agent": agent, "skipped": reason}
    ids = test_tasks(tasks)
    with private_domain() as domain, hosts(2) as (search_host, replica_host):
        serve = ServeProcess(domain, ["--network", "subnet", *serve_models], work / f"{agent}_serve",
                             prefix=replica_host.command([]), cwd=REPO)
        try:
            serve.wait_ready()
            counters = f"/sys/class/net/{_interface(search_host)}/statistics/"

            def moved() -> int:
                return sum(int(_in_host(search_host, ["cat", counters + name]))
                           for name in ("rx_bytes", "tx_bytes"))
            before = moved()
            out = work / f"{agent}_bytes"
            launch = subprocess.run(search_host.command([
                sys.executable, "-m", "phyre_ros.cli", "launch", "--tasks", ",".join(ids),
                "--k", str(K), "--replicas", "1", "--domain", str(domain),
                "--network", "subnet", *launch_models, "--out", str(out)]),
                cwd=REPO, capture_output=True, text=True, timeout=1800)
            if launch.returncode != 0:
                raise RuntimeError(launch.stdout[-2000:] + launch.stderr[-2000:])
            total = moved() - before
        finally:
            serve.stop()
    actions = sum(1 for _ in read_records(out / "rollouts.mcap"))
    return {"agent": agent, "tasks": tasks, "actions": actions, "bytes": total,
            "bytes_per_action": total / actions}


def _in_host(host, argv: list[str]) -> str:
    return subprocess.run(["ip", "netns", "exec", host.namespace, *argv], capture_output=True,
                          text=True, check=True, timeout=30).stdout.strip()


def _interface(host) -> str:
    """The host's one interface besides loopback."""
    names = _in_host(host, ["ls", "/sys/class/net"]).split()
    return next(n for n in names if n != "lo")


# Assumed, not measured (no GPU was lent to the session that wrote this): a GPU host has 16 cores
# (as the H100 hosts of this project's device tool) and runs the models in float32 at half of an
# H100's 67 TFLOP/s.
GPU_HOST_CORES = 16
GPU_FLOPS = 0.5 * 67e12
LINK_BYTES_PER_S = 125e6  # a 1 Gbit/s link into the search host
MODELLED = ("oracle_touch", "dec_joint")  # the agents whose bytes per action are measured here


def study_model(scaling: list[dict], network: list[dict]) -> dict:
    """The 10-fold, two-setup study's wall time with N hosts, from the measured rates."""
    speed = json.loads((REPO / "bench" / "results" / "rank_speed.json").read_text())["agents"]
    efficiency = {row["replicas"]: row["efficiency"] for row in scaling}
    per_action = {row["agent"]: row["bytes_per_action"] for row in network if "bytes" in row}
    assumptions = [
        "a host of this kind serves all three kinds at the graph rate bench/rank_speed.py "
        "measured on this machine kind (2 cores)",
        "N hosts add up with the efficiency measured here for N replicas",
        "one search node drives them all; it keeps up only to the rate at which it would be "
        "busy all the time: bench/rank_speed.py's graph rate over the search node's busy "
        "share (its CPU seconds over the run's seconds)",
        f"a GPU host has {GPU_HOST_CORES} cores for its simulator (each at this machine's "
        f"simulator rate, the graph rate over the sim node's busy share) and runs the model in "
        f"float32 at {cut(GPU_FLOPS / 1e12, 1)} TFLOP/s (half an H100's 67): assumed, not measured",
        f"the search host's link carries {cut(LINK_BYTES_PER_S / 1e6, 0)} MB/s (1 Gbit/s) of "
        f"the bytes per action measured here",
    ]
    model = {}
    for agent in MODELLED:
        row = speed[agent]
        rate = row["graph"]["actions_per_s"]
        busy = row["graph"]["node_busy"]
        search_cap = rate / busy["search"]
        link_cap = LINK_BYTES_PER_S / per_action[agent] if agent in per_action else float("inf")
        flops = row["model_alone"]["flops_per_action"]  # 0 for the oracle: it simulates
        gpu_host = min(rate / busy["sim"] * GPU_HOST_CORES,
                       GPU_FLOPS / flops if flops else float("inf"))
        rows = []
        for n in sorted(efficiency):
            cpu = min(rate * n * efficiency[n], search_cap, link_cap)
            gpu = min(gpu_host * n * efficiency[n], search_cap, link_cap)
            rows.append({"hosts": n, "cpu_hosts_actions_per_s": cpu,
                         "cpu_hosts_h": STUDY_ACTIONS / cpu / 3600,
                         "gpu_hosts_actions_per_s": gpu,
                         "gpu_hosts_h": STUDY_ACTIONS / gpu / 3600})
        model[agent] = {"graph_actions_per_s": rate, "search_cap_actions_per_s": search_cap,
                        "link_cap_actions_per_s": link_cap,
                        "gpu_host_actions_per_s": gpu_host, "rows": rows}
    return {"study_actions": STUDY_ACTIONS, "assumptions": assumptions, "agents": model}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicas", default="1,2,4,8")
    ap.add_argument("--delay", type=float, default=2.0, help="s per forward-model batch")
    ap.add_argument("--rounds", type=int, default=4, help="batch pairs each replica serves")
    ap.add_argument("--fwd", default="static", help="the replicas' forward model (static: the last "
                    "context frame held, the cheapest to compute; oracle: the simulator)")
    ap.add_argument("--bytes-tasks", type=int, default=10, help="tasks of each bytes run")
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "scale_out.json"))
    args = ap.parse_args()
    started = time.time()
    with tempfile.TemporaryDirectory(prefix="scale_out_") as tmp:
        work = Path(tmp)
        scaling = [run_replicas(int(n), args.delay, args.rounds, args.fwd, work)
                   for n in args.replicas.split(",")]
        one = next(row["rollouts_per_s"] for row in scaling if row["replicas"] == 1)
        for row in scaling:
            row["efficiency"] = row["rollouts_per_s"] / (row["replicas"] * one)
        models = ["--fwd", f"dec_joint:{DEMO_CHECKPOINT}",
                  "--classifier", f"conv3d_latent:{DEMO_CHECKPOINT}"]
        network = [bytes_per_action(work, "oracle_touch", ["--tau", "3"], [], args.bytes_tasks),
                   bytes_per_action(work, "dec_joint", ["--tau", "1", *models], models,
                                    args.bytes_tasks)]
    model = study_model(scaling, network)
    print(f"{args.fwd} forward-model replicas answering a batch {args.delay} s late, K = {K}:")
    print("| replicas | tasks | rollouts/s | ideal | efficiency (vs N × one) | cores busy |\n"
          "|---|---|---|---|---|---|")
    for row in scaling:
        print(f"| {row['replicas']} | {row['tasks']} | {cut(row['rollouts_per_s'], 1)} | "
              f"{cut(row['ideal_rollouts_per_s'], 1)} | {cut(row['efficiency'], 2)} | "
              f"{cut(row['cores_busy'], 2)} |")
    for row in network:
        if "skipped" in row:
            print(f"bytes per action, {row['agent']}: not measured ({row['skipped']})")
        else:
            print(f"bytes per action through the search host's interface, {row['agent']}: "
                  f"{int(row['bytes_per_action'])} ({row['actions']} actions, {row['tasks']} tasks)")
    print(f"the study at the paper's protocol ({STUDY_ACTIONS:,} ranked actions), hours:")
    print("| agent | " + " | ".join(f"{n} hosts: CPU / GPU" for n in sorted(
        row["replicas"] for row in scaling)) + " | one search node keeps up to |")
    print("|---" * (2 + len(scaling)) + "|")
    for agent, entry in model["agents"].items():
        print(f"| {agent} | " + " | ".join(f"{cut(r['cpu_hosts_h'], 1)} / {cut(r['gpu_hosts_h'], 2)}"
                                          for r in entry["rows"]) +
              f" | {int(entry['search_cap_actions_per_s'])} actions/s |")
    print("assumptions:\n- " + "\n- ".join(model["assumptions"]))
    Path(args.out).write_text(json.dumps({
        "command": "python bench/scale_out.py " + " ".join(sys.argv[1:]),
        "git_revision": git_revision(), "seconds": time.time() - started,
        "delay_s": args.delay, "fwd": args.fwd, "task_set": TASK_SET, "k": K, "scaling": scaling,
        "network": network, "study": model}, indent=1))
    print(f"→ {args.out}")


if __name__ == "__main__":
    main()
