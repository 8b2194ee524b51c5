"""Many clients at once on one simulator node: is every request answered, and does memory settle?

  python bench/service_load.py [--calls 1000] [--clients 1,4,16] [--actions 50]

For each client count C, a sim node is started (as ``phyre-ros launch`` starts it) and C client
processes share ``--calls`` ``~/simulate`` calls of ``--actions`` actions each between them (each
client one call at a time, as the search does), the context frames the search asks for (3 frames
at 256 px, ``frames_only``). A client sends each request once, never again, and counts it
unanswered if no response comes within 60 s. Prints per C: requests answered and unanswered, the
median and slowest answer, and the sim node's memory (its worker processes included) when started,
after the first tenth of the run, halfway and at the end. Writes bench/results/service_load.json.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ANSWER_WAIT_S = 60.0


def client(domain: int, calls: int, actions: int, frames: int, seed: int) -> dict:
    """One client process: ``calls`` requests, one at a time; → answered, unanswered, seconds."""
    from phyre_bench.taskset import load_tasks
    from phyre_msgs.srv import Simulate
    from phyre_ros.graph import client_node
    from ros_glue.services import open_client, wait_for
    rng = np.random.default_rng(seed)
    task_ids = sorted(load_tasks())
    answered, unanswered, seconds, lost_at = 0, 0, [], []
    with client_node(domain, f"load_client_{seed}") as node:
        sim = open_client(node, Simulate, "/sim/simulate")
        if not sim.wait_for_service(timeout_sec=60):
            raise SystemExit("no simulator")
        for number in range(calls):
            request = Simulate.Request(
                task_id=task_ids[int(rng.integers(len(task_ids)))], frames=frames, frames_only=True,
                actions=rng.random((actions, 3)).astype(np.float32).ravel().tolist())
            start = time.monotonic()
            try:
                wait_for(sim.call_async(request), ANSWER_WAIT_S)
                answered += 1
                seconds.append(time.monotonic() - start)
            except TimeoutError:
                unanswered += 1
                lost_at.append(number)
    return {"answered": answered, "unanswered": unanswered, "seconds": seconds,
            "lost_at": lost_at}


def rss_mb(pid: int) -> float:
    """Resident memory of ``pid`` and all its descendants, MB."""
    from phyre_ros.launch import _process_stats
    stats = _process_stats()
    todo, total = [pid], 0.0
    while todo:
        p = todo.pop()
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) / 1024
        except OSError:
            continue
        todo += [child for child, (parent, _) in stats.items() if parent == p]
    return total


def run(clients: int, calls: int, actions: int, frames: int, work: Path) -> dict:
    from phyre_ros.graph import Graph, private_domain
    from phyre_ros.launch import NodeSpec
    with private_domain() as domain, Graph(work / f"c{clients}", [NodeSpec("sim", "sim")],
                                           domain) as graph:
        pid = graph.launcher.procs["sim"].pid
        memory = {"started": rss_mb(pid)}
        shares = [calls // clients + (i < calls % clients) for i in range(clients)]
        procs = [subprocess.Popen([sys.executable, __file__, "--client", str(domain), str(n),
                                   str(actions), str(frames), str(i)], stdout=subprocess.PIPE, text=True)
                 for i, n in enumerate(shares)]
        # Memory sampled twice a second while the clients run.
        samples, finished = [], threading.Event()

        def sample():
            while not finished.wait(0.5):
                samples.append((time.monotonic(), rss_mb(pid)))
        sampler = threading.Thread(target=sample, daemon=True)
        start = time.monotonic()
        sampler.start()
        results = [json.loads(p.communicate(timeout=3600)[0].strip().splitlines()[-1])
                   for p in procs]
        finished.set()
        sampler.join()
        elapsed = time.monotonic() - start
        for label, share in (("after a tenth", 0.1), ("halfway", 0.5)):
            instant = start + share * elapsed
            memory[label] = min(samples, key=lambda ts: abs(ts[0] - instant))[1] \
                if samples else memory["started"]
        memory["end"] = rss_mb(pid)
    seconds = [s for r in results for s in r["seconds"]]
    return {"clients": clients, "calls": calls, "answered": sum(r["answered"] for r in results),
            "unanswered": sum(r["unanswered"] for r in results),
            # which call of its client each unanswered one was (0: the first)
            "lost_at": sorted(n for r in results for n in r["lost_at"]),
            "median_s": statistics.median(seconds) if seconds else None,
            "slowest_s": max(seconds, default=None), "memory_mb": memory}


def table(rows: list) -> str:
    lines = ["| clients | answered | unanswered | median answer (s) | slowest (s) | sim memory "
             "start → a tenth → half → end (MB) |", "|---|---|---|---|---|---|"]
    for r in rows:
        m = r["memory_mb"]
        lines.append(f"| {r['clients']} | {r['answered']} | {r['unanswered']} | "
                     f"{int(r['median_s'] * 1000) / 1000:.3f} | {int(r['slowest_s'] * 100) / 100:.2f} | "
                     f"{m['started']:.0f} → {m['after a tenth']:.0f} → {m['halfway']:.0f} → "
                     f"{m['end']:.0f} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=1000)
    parser.add_argument("--clients", default="1,4,16")
    parser.add_argument("--actions", type=int, default=50)
    parser.add_argument("--frames", type=int, default=3, help="context frames per action")
    parser.add_argument("--client", nargs=5, type=int, help=argparse.SUPPRESS,
                        metavar=("DOMAIN", "CALLS", "ACTIONS", "FRAMES", "SEED"))
    args = parser.parse_args(argv)
    if args.client:
        print(json.dumps(client(*args.client)), flush=True)
        return
    from phyre_bench.revision import git_revision
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for clients in (int(c) for c in args.clients.split(",")):
            rows.append(run(clients, args.calls, args.actions, args.frames, Path(tmp)))
            print(rows[-1], flush=True)
    print(f"{args.calls} ~/simulate calls of {args.actions} actions each per row, "
          f"{args.frames} frames each")
    print(table(rows))
    out = Path(__file__).parent / "results" / "service_load.json"
    out.write_text(json.dumps({"git_revision": git_revision(), "actions": args.actions,
                               "frames": args.frames,
                               "rows": rows}, indent=1))
    print(f"→ {out}")


if __name__ == "__main__":
    main()
