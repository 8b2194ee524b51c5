"""A search spread over replicas (`phyre-ros launch --replicas` with `phyre-ros serve`s), on this
host and over "hosts" that are network namespaces (``tests/netns.py``): the same report as a graph of
its own, the batches spread over the replicas, one serve hung (SIGSTOP) or every process of a host
killed (SIGKILL) mid-run without a rollout lost or recorded twice, a serve that joins late gets
batches, and with no replica left the run stops, to resume later."""
import collections
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from phyre_bench.taskset import load_tasks
from phyre_ros.graph import LaunchConfig, private_domain, run_launch
from phyre_ros.offline import read_records
from phyre_ros.serve import ServeProcess
from search_node.progress import FILE as PROGRESS_FILE
from search_node.search import SearchConfig, select_tasks

from .netns import hosts
from .test_resume import _alive, _descendants
from .waiting import until

pytestmark = pytest.mark.slow  # real node processes

FWD_DELAY_S = 0.5  # per forward-model batch: the run lasts long enough for a serve to join
DEADLINE_S = 10.0  # a replica that holds a batch longer is lost


def _tasks(count: int) -> tuple:
    return tuple(select_tasks(SearchConfig(tasks_per_template=0), list(load_tasks()))[:count])


REPO = Path(__file__).resolve().parent.parent


class Serve(ServeProcess):
    """A serve of all three kinds with a slow forward model; on ``host`` (a ``netns.Host``) in
    the multi-host mode, or on this host."""

    def __init__(self, domain: int, logs: Path, host=None):
        super().__init__(domain, ["--fwd-delay", str(FWD_DELAY_S)] +
                         (["--network", "subnet"] if host else []), logs,
                         prefix=host.command([]) if host else [], cwd=REPO)
        self.host = host

    def kill_all(self) -> None:
        """SIGKILL to the serve and every process under it (on a host: every process in it), as
        when its host goes down."""
        pids = _descendants(self.proc.pid) | {self.proc.pid}
        if self.host:
            listed = subprocess.run(["ip", "netns", "pids", self.host.namespace],
                                    capture_output=True, text=True, timeout=30).stdout
            pids |= {int(pid) for pid in listed.split()}
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait(30)

    def hang(self) -> None:
        """SIGSTOP to the serve and its replicas: they keep their sockets, so requests still reach
        them, and never answer."""
        self._stopped = _descendants(self.proc.pid) | {self.proc.pid}
        for pid in self._stopped:
            os.kill(pid, signal.SIGSTOP)

    def stop(self) -> None:
        for pid in getattr(self, "_stopped", ()):
            os.kill(pid, signal.SIGCONT)
        group = _descendants(self.proc.pid)
        super().stop()
        until(lambda: not any(_alive(pid) for pid in group), 30, "replicas outlived a serve")


def _rollouts(report: dict) -> list:
    return list(read_records(report["mcap"]))


def _graph_config(tmp_path: Path) -> Path:
    """A graph config whose search gives a replica DEADLINE_S to answer a batch."""
    path = tmp_path / "graph.yaml"
    path.write_text(f"search:\n  kind: search\n  params:\n    service_timeout: {DEADLINE_S}\n")
    return path


def _tasks_done(out: Path) -> int:
    path = out / PROGRESS_FILE
    return len(path.read_text().splitlines()) - 1 if path.exists() else 0  # line 1: the config


class Background:
    """``run_launch(config)`` in a thread of its own, while the test changes the replicas."""

    def __init__(self, config: LaunchConfig):
        self.config, self.outcome = config, {}
        self.thread = threading.Thread(target=self._run)
        self.thread.start()

    def _run(self):
        try:
            self.outcome["result"] = run_launch(self.config)
        except BaseException as err:  # raised in the test's thread by result()
            self.outcome["error"] = err

    def wait_for_tasks(self, count: int) -> None:
        until(lambda: _tasks_done(self.config.out) >= count or not self.thread.is_alive(), 300,
              "no task finished")

    def result(self, timeout: float = 600):
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the run did not end"
        if "error" in self.outcome:
            raise self.outcome["error"]
        return self.outcome["result"]


def test_replicas_share_a_run_survive_a_hung_serve_and_take_a_late_one(tmp_path):
    tasks = _tasks(60)
    alone = run_launch(LaunchConfig(out=tmp_path / "alone", task_ids=tasks, k=100))
    with private_domain() as domain:
        first, hung = Serve(domain, tmp_path / "a"), Serve(domain, tmp_path / "b")
        late = None
        try:
            first.wait_ready()
            hung.wait_ready()
            run = Background(LaunchConfig(out=tmp_path / "spread", task_ids=tasks, k=100,
                                          replicas="2", domain=domain,
                                          graph_config=_graph_config(tmp_path)))
            run.wait_for_tasks(3)
            hung.hang()  # a replica that accepts batches and never answers counts as lost
            late = Serve(domain, tmp_path / "c")
            late.wait_ready()
            spread = run.result()
        finally:
            for serve in (first, hung, late):
                if serve is not None:
                    serve.stop()
    assert spread.reports[10]["auccess"] == alone.reports[10]["auccess"]
    assert spread.reports[10]["num_tasks"] == len(tasks)
    reference = _rollouts(alone.reports[10])
    records = _rollouts(spread.reports[10])
    key = lambda r: (r.task_id, tuple(r.action))  # noqa: E731
    # every rollout once, each with the same score as in the graph of its own
    assert collections.Counter(map(key, records)) == collections.Counter(map(key, reference))
    assert {key(r): r.score for r in records} == {key(r): r.score for r in reference}
    served = collections.Counter(name for r in records for name in
                                 (r.simulator_node, r.forward_model_node, r.classifier_node))
    for serve in (first, hung, late):
        assert serve.names and all(served[name] > 0 for name in serve.names), \
            (serve.names, served)


def test_with_no_replica_left_the_run_stops_in_one_line_and_resumes(tmp_path):
    tasks = _tasks(30)
    alone = run_launch(LaunchConfig(out=tmp_path / "alone", task_ids=tasks, k=100))
    config = dict(out=tmp_path / "spread", task_ids=tasks, k=100, replicas="1",
                  graph_config=_graph_config(tmp_path))
    with private_domain() as domain:
        only = Serve(domain, tmp_path / "a")
        again = None
        try:
            only.wait_ready()
            run = Background(LaunchConfig(**config, domain=domain))
            run.wait_for_tasks(3)
            only.kill_all()
            with pytest.raises(RuntimeError) as stopped:
                run.result()
            message = str(stopped.value)
            assert "replica is left" in message and "resumes" in message and "\n" not in message
            assert 3 <= _tasks_done(tmp_path / "spread") < len(tasks)
            again = Serve(domain, tmp_path / "b")
            again.wait_ready()
            resumed = run_launch(LaunchConfig(**config, domain=domain))
        finally:
            for serve in (only, again):
                if serve is not None:
                    serve.stop()
    assert resumed.reports[10]["auccess"] == alone.reports[10]["auccess"]
    key = lambda r: (r.task_id, tuple(r.action))  # noqa: E731
    assert collections.Counter(map(key, _rollouts(resumed.reports[10]))) == \
        collections.Counter(map(key, _rollouts(alone.reports[10])))
    served = {r.forward_model_node for r in _rollouts(resumed.reports[10])}
    assert served == {n for n in only.names | again.names if n.startswith("fwd_")}


def test_replicas_on_other_hosts_share_a_run_and_survive_a_host_going_down(tmp_path):
    # Four hosts on one subnet: the search on one, serves on two, and a third serve joining
    # after every process of the second host is killed.
    tasks = _tasks(60)
    graph_config = _graph_config(tmp_path)
    alone = run_launch(LaunchConfig(out=tmp_path / "alone", task_ids=tasks, k=100))
    with private_domain() as domain, hosts(4) as (search_host, host_a, host_b, host_c):
        first, lost = Serve(domain, tmp_path / "a", host_a), Serve(domain, tmp_path / "b", host_b)
        late = launch = None
        try:
            first.wait_ready()
            lost.wait_ready()
            launch = subprocess.Popen(search_host.command([
                sys.executable, "-m", "phyre_ros.cli", "launch", "--tasks", ",".join(tasks),
                "--k", "100", "--replicas", "2", "--domain", str(domain), "--network", "subnet",
                "--config", str(graph_config), "--out", str(tmp_path / "spread")]),
                cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            until(lambda: _tasks_done(tmp_path / "spread") >= 3 or launch.poll() is not None,
                  300, "no task finished")
            lost.kill_all()
            late = Serve(domain, tmp_path / "c", host_c)
            late.wait_ready()
            output, _ = launch.communicate(timeout=600)
            assert launch.returncode == 0, output[-3000:]
        finally:
            if launch is not None and launch.poll() is None:
                launch.kill()
            for serve in (first, lost, late):
                if serve is not None:
                    serve.stop()
    report = json.loads((tmp_path / "spread" / "report.json").read_text())
    assert report["auccess"] == alone.reports[10]["auccess"]
    key = lambda r: (r.task_id, tuple(r.action))  # noqa: E731
    records = _rollouts(report)
    assert collections.Counter(map(key, records)) == \
        collections.Counter(map(key, _rollouts(alone.reports[10])))
    served = collections.Counter(name for r in records for name in
                                 (r.simulator_node, r.forward_model_node, r.classifier_node))
    for serve in (first, lost, late):
        assert serve.names and all(served[name] > 0 for name in serve.names), \
            (serve.names, served)
