"""Faults injected into running evaluations, and what they cost.

  python bench/fault_injection.py [--tasks-per-template 2] [--k 100] [--repeats 1]

One graph (oracle + touch, the default config) evaluates the same tasks (fold 0 of
ball_within_template) once unfaulted, then once per fault: kill -9 of the sim, forward-model,
classifier and search nodes after 2 tasks (``phyre_ros.faults``). Then the launcher itself:
``phyre-ros launch`` killed with SIGKILL, SIGTERM and SIGINT after 2 tasks and started again with
the same command, which resumes the run. For each fault it prints whether the run survived (it
completed, with every node restarted), the AUCCESS difference from the unfaulted run, the
rollouts lost and duplicated (against the unfaulted run's, counted by (task, action, score)),
whether the second launch resumed the first (a signal after the last task leaves nothing to
resume), and the stall: how much longer the first task after a node's kill took than a typical one. A
launcher fault has no stall: the user starts it again. Writes bench/results/fault_injection.json.
"""
from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from domain_coordinator import domain_id

from phyre_bench.cache import SHIPPED_CACHE
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_msgs.action import Evaluate
from phyre_ros.faults import evaluate_with_fault, rollout_counts
from phyre_ros.graph import DEFAULT_CONFIG, Graph
from phyre_ros.launch import load_graph_config
from search_node.search import SearchConfig, select_tasks

NODES = ("sim", "fwd", "classifier", "search")
LAUNCHER_SIGNALS = {"SIGKILL": signal.SIGKILL, "SIGTERM": signal.SIGTERM, "SIGINT": signal.SIGINT}


def lost_and_duplicated(reference, counts) -> tuple[int, int]:
    lost = sum(max(n - counts.get(key, 0), 0) for key, n in reference.items())
    duplicated = sum(max(n - reference.get(key, 0), 0) for key, n in counts.items())
    return lost, duplicated


def row(fault: str, survived: bool, report: dict | None, reference: dict, counts,
        reference_counts, stall) -> dict:
    lost, duplicated = lost_and_duplicated(reference_counts, counts) if counts else (None, None)
    return {"fault": fault, "survived": survived,
            "auccess_diff": None if report is None else report["auccess"] - reference["auccess"],
            "lost": lost, "duplicated": duplicated, "stall_s": stall}


def node_faults(tasks, k, work: Path, repeats: int) -> tuple[dict, dict, list]:
    specs = load_graph_config(DEFAULT_CONFIG)
    goal = lambda out: Evaluate.Goal(setup="ball_within_template", fold=0, tasks=tasks, k=k,  # noqa: E731
                                     tau=3, tau_prime=10, out_dir=str(out))
    rows = []
    with domain_id() as domain, Graph(work / "graph", specs, domain) as graph:
        evaluate_with_fault(graph, goal(work / "unfaulted"))
        reference = json.loads((work / "unfaulted" / "report.json").read_text())
        reference_counts = rollout_counts(work / "unfaulted" / "rollouts.mcap")
        for repeat in range(repeats):
            for victim in NODES:
                out = work / f"kill_{victim}_{repeat}"
                try:
                    outcome = evaluate_with_fault(graph, goal(out), victim)
                except (RuntimeError, TimeoutError) as err:
                    print(f"kill -9 {victim}: not survived: {err}", file=sys.stderr)
                    rows.append(row(f"kill -9 {victim}", False, None, reference, None,
                                    reference_counts, None))
                    continue
                report = json.loads((out / "report.json").read_text())
                rows.append(row(f"kill -9 {victim}", outcome.restarts == 1, report, reference,
                                rollout_counts(out / "rollouts.mcap"), reference_counts,
                                outcome.stall_s))
                print(rows[-1], flush=True)
    return reference, reference_counts, rows


def launcher_faults(tasks, k, work: Path, reference, reference_counts) -> list:
    rows = []
    for name, sig in LAUNCHER_SIGNALS.items():
        out = work / f"launcher_{name}"
        command = [sys.executable, "-m", "phyre_ros.cli", "launch", "--tasks", ",".join(tasks),
                   "--k", str(k), "--cache", str(SHIPPED_CACHE), "--out", str(out)]
        # SIGINT as a terminal sends it: a process started in the background inherits it ignored.
        launcher = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                    preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        progress = out / "progress.jsonl"
        deadline = time.monotonic() + 600
        while not (progress.exists() and len(progress.read_text().splitlines()) >= 3):
            if launcher.poll() is not None or time.monotonic() > deadline:
                break
            time.sleep(0.1)  # polling another process's file; bounded by the deadline
        launcher.send_signal(sig)
        launcher.wait(120)
        finished_before = (out / "report.json").exists()  # the signal came after the last task
        again = subprocess.run(command, capture_output=True, text=True, timeout=1800)
        report = json.loads((out / "report.json").read_text()) if again.returncode == 0 else None
        counts = rollout_counts(out / "rollouts.mcap")
        lost, duplicated = lost_and_duplicated(reference_counts, counts)
        survived = report is not None and report["attempts"] == reference["attempts"] and \
            not lost and not duplicated
        resumed = "resuming" in (out / "logs" / "search.log").read_text()
        rows.append(row(f"launcher {name}, then the same command", survived, report, reference,
                        counts, reference_counts, None) |
                    {"resumed": resumed, "finished_before_the_signal": finished_before})
        print(rows[-1], flush=True)
    return rows


def table(rows: list) -> str:
    lines = ["| fault | survived | AUCCESS diff | lost | duplicated | resumed | stall (s) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        diff = "—" if r["auccess_diff"] is None else f"{100 * r['auccess_diff']:+.2f}"
        stall = "—" if r["stall_s"] is None else f"{int(r['stall_s'] * 10) / 10:.1f}"  # cut
        lines.append(f"| {r['fault']} | {'yes' if r['survived'] else 'no'} | {diff} | "
                     f"{'—' if r['lost'] is None else r['lost']} | "
                     f"{'—' if r['duplicated'] is None else r['duplicated']} | "
                     f"{({True: 'yes', False: 'no'}).get(r.get('resumed'), '—')} | {stall} |")
    survived = sum(r["survived"] for r in rows)
    lines.append(f"\n{survived} of {len(rows)} faults survived")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks-per-template", type=int, default=2)
    parser.add_argument("--k", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=1, help="kills of each node")
    args = parser.parse_args(argv)
    tasks = select_tasks(SearchConfig(tasks_per_template=args.tasks_per_template),
                         list(load_tasks()))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        reference, counts, rows = node_faults(tasks, args.k, work, args.repeats)
        rows += launcher_faults(tasks, args.k, work, reference, counts)
    print(f"{len(tasks)} tasks of ball_within_template fold 0, K={args.k}, oracle + touch; "
          f"unfaulted AUCCESS {100 * reference['auccess']:.2f}, "
          f"{sum(counts.values())} rollouts")
    print(table(rows))
    out = Path(__file__).parent / "results" / "fault_injection.json"
    out.write_text(json.dumps({"git_revision": git_revision(), "tasks": len(tasks), "k": args.k,
                               "unfaulted_auccess": reference["auccess"],
                               "rollouts": sum(counts.values()), "rows": rows}, indent=1))
    print(f"→ {out}")


if __name__ == "__main__":
    main()
