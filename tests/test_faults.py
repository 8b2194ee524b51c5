"""Faults in a running graph: kill -9 of any node in the middle of an evaluation costs nothing. The
launcher restarts the node, lost requests are sent again (a restarted search node is sent its goal
again and resumes from its log), and the run ends with the unfaulted report, bit-identical, and
exactly one rollout per valid action."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from phyre_bench.cache import ActionCache, build_cache
from phyre_bench.processes import tree_cpu_seconds
from phyre_bench.taskset import load_tasks
from phyre_ros.faults import evaluate_with_fault, rollout_counts
from phyre_ros.graph import DEFAULT_CONFIG, Graph
from phyre_ros.launch import load_graph_config, ros_environment
from search_node.search import SearchConfig, select_tasks

from .test_resume import _alive, _children
from .waiting import until

pytestmark = pytest.mark.slow  # real node processes

K = 30


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from domain_coordinator import domain_id
    out = tmp_path_factory.mktemp("faults")
    ids = select_tasks(SearchConfig(tasks_per_template=1), list(load_tasks()))[:8]
    cache_path = out / "cache.npz"
    build_cache(ids, K, workers=1, work_dir=out / "work", progress=False).save(cache_path)
    specs = load_graph_config(DEFAULT_CONFIG, {"search": {"cache": str(cache_path), "batch": 8}})
    with domain_id() as domain, Graph(out, specs, domain) as g:
        g.task_ids, g.cache_path = ids, cache_path
        yield g


def _goal(graph, out_dir):
    from phyre_msgs.action import Evaluate
    return Evaluate.Goal(setup="ball_within_template", fold=0, tasks=graph.task_ids, k=K, tau=1,
                         tau_prime=4, out_dir=str(out_dir))


@pytest.fixture(scope="module")
def unfaulted(graph, tmp_path_factory):
    out = tmp_path_factory.mktemp("unfaulted")
    evaluate_with_fault(graph, _goal(graph, out))
    return json.loads((out / "report.json").read_text()), rollout_counts(out / "rollouts.mcap")


@pytest.mark.parametrize("victim", ["sim", "fwd", "classifier", "search"])
def test_a_killed_node_costs_the_run_nothing(graph, unfaulted, tmp_path, victim):
    report, rollouts = unfaulted
    outcome = evaluate_with_fault(graph, _goal(graph, tmp_path), victim, sig=signal.SIGKILL)
    assert outcome.restarts == 1 and outcome.result.success
    again = json.loads((tmp_path / "report.json").read_text())
    assert again["attempts"] == report["attempts"] and again["auccess"] == report["auccess"]
    counts = rollout_counts(tmp_path / "rollouts.mcap")
    assert counts == rollouts and set(counts.values()) == {1}
    cache = ActionCache.load(graph.cache_path)
    assert sum(counts.values()) == sum(int((cache.statuses_for(t)[:K] != 0).sum())
                                       for t in graph.task_ids)  # one per valid action
    assert outcome.stall_s is not None  # the kill came mid-run (bench/fault_injection.py times it)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("workers", [1, 2])
def test_a_busy_simulator_stops_within_a_second_of_a_signal(sig, workers):
    """In the middle of long simulate calls (its pool's too), the sim node exits on SIGINT or
    SIGTERM at once, with its worker processes, instead of finishing the queued calls first."""
    from phyre_msgs.srv import Simulate
    from phyre_ros.graph import client_node, private_domain
    from ros_glue.services import open_client
    actions = np.random.default_rng(0).random((1000, 3)).astype(np.float32).ravel().tolist()
    with private_domain() as domain, client_node(domain, "busy_client") as node:
        env = ros_environment(domain)
        sim = subprocess.Popen([sys.executable, "-m", "phyre_sim_node.node", "--ros-args", "-p",
                                f"workers:={workers}"], env=env, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            client = open_client(node, Simulate, "/sim/simulate")
            assert client.wait_for_service(timeout_sec=60)
            start = tree_cpu_seconds(sim.pid)  # the node and its workers, once they are up
            for _ in range(12):  # runs to their ends: several seconds of work
                client.call_async(Simulate.Request(task_id="00000:000", actions=actions))
            busy = lambda: tree_cpu_seconds(sim.pid) - start > 1.0  # noqa: E731
            until(busy, 60, "the simulator never got busy")
            workers_before = _children(sim.pid)
            sent = time.monotonic()
            sim.send_signal(sig)
            sim.wait(10)
            # Within a second on a quiet machine; the queued work would have held it ~7 s. The
            # bound leaves room for a loaded one.
            assert time.monotonic() - sent < 3.0
            until(lambda: not any(os.path.exists(f"/proc/{p}") and _alive(p)
                                  for p in workers_before), 5, "its workers outlived it")
        finally:
            _kill_group(sim.pid)


def _kill_group(leader: int) -> None:
    """Every process of the group ``leader`` started, itself included, even once it has ended."""
    try:
        os.killpg(leader, signal.SIGKILL)
    except ProcessLookupError:
        pass


def test_pool_workers_die_with_their_parent_even_where_a_sibling_died_holding_the_queue():
    """A simulation pool's workers end with the process that made it, even where nothing would
    wake them. An idle pool's workers wait for tasks, one of them holding the task queue's lock:
    killed, it leaves the lock taken and its siblings, the replacements the pool starts included,
    asleep on it for good, where the end of the queue's pipe would have told them to stop."""
    script = ("import sys; from phyre_bench.batch import make_pool; pool = make_pool(2); "
              "print(*[p.pid for p in pool._pool], flush=True); sys.stdin.read()")
    parent = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        first = [int(pid) for pid in parent.stdout.readline().split()]
        until(lambda: all(map(_waiting, first)), 30, "the pool's workers never started")
        for pid in first:
            os.kill(pid, signal.SIGKILL)

        def replacements():
            return [p for p in _children(parent.pid) if p not in first and _alive(p)
                    and b"spawn_main" in open(f"/proc/{p}/cmdline", "rb").read()]
        until(lambda: len(replacements()) == 2 and all(map(_waiting, replacements())), 30,
              "the pool never replaced its workers")
        workers = replacements()
        parent.kill()
        parent.wait(10)
        until(lambda: not any(_alive(p) for p in workers), 10, "the workers outlived their parent")
    finally:
        _kill_group(parent.pid)


def _waiting(worker: int) -> bool:
    """Whether a pool worker is past its initializer (it ignores SIGINT from then on) and asleep,
    as it is only once it waits for a task."""
    with open(f"/proc/{worker}/status") as f:
        fields = dict(line.split(":", 1) for line in f)
    ignored = int(fields["SigIgn"].split()[0], 16)
    return bool(ignored & (1 << (signal.SIGINT - 1))) and fields["State"].split()[0] == "S"
