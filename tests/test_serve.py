"""`phyre-ros serve` starts node replicas that a search elsewhere in the ROS domain can call: two
serves side by side give replicas of distinct names, every replica answers, and Ctrl-C ends them."""
import signal
import subprocess
import sys
import threading

import pytest

from phyre_bench.taskset import load_tasks
from phyre_msgs.srv import Score, Simulate
from phyre_ros.graph import client_node, private_domain
from ros_glue.services import call, open_client

from .test_resume import _alive, _descendants
from .waiting import until

pytestmark = pytest.mark.slow  # real node processes


def _serve(domain: int, logs) -> tuple[subprocess.Popen, list]:
    proc = subprocess.Popen([sys.executable, "-m", "phyre_ros.cli", "serve", "--nodes",
                             "sim,classifier", "--domain", str(domain), "--logs", str(logs)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines: list = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    return proc, lines


def test_replicas_of_two_serves_have_their_own_names_and_answer(tmp_path):
    task = sorted(load_tasks())[0]
    with private_domain() as domain:
        serves = [_serve(domain, tmp_path / f"serve{i}") for i in range(2)]
        try:
            for proc, lines in serves:
                until(lambda p=proc, out=lines: any("serving until Ctrl-C" in line for line in out)
                      or p.poll() is not None, 120, "a serve never got ready")
                assert proc.poll() is None, proc.stderr.read()
            names = [line.split()[0] for _, lines in serves for line in lines if " serves " in line]
            assert len(names) == len(set(names)) == 4  # sim and classifier of each, all distinct
            with client_node(domain, "serve_client") as node:
                for name in names:
                    if name.startswith("sim_"):
                        res = call(open_client(node, Simulate, f"/{name}/simulate"),
                                   Simulate.Request(task_id=task, actions=[0.5, 0.9, 0.3]), 60)
                        assert res.success and len(res.statuses) == 1
                    else:
                        res = call(open_client(node, Score, f"/{name}/score"),
                                   Score.Request(rollouts=0), 60)
                        assert not res.success and "empty" in res.message  # it answers
            nodes = [_descendants(proc.pid) for proc, _ in serves]
            for proc, _ in serves:
                proc.send_signal(signal.SIGINT)
            for proc, _ in serves:
                proc.wait(60)
                assert proc.returncode == 130
            assert not any(_alive(pid) for group in nodes for pid in group)
        finally:
            for proc, _ in serves:
                proc.kill()
