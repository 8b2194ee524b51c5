"""Bring your own model: examples/my_forward_model, a forward-model node that imports nothing of this
project, serves the real graph as its own process (started as its README says) and answers the
Rollout contract; the MCAP names it and `fpa_table` scores it per model."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from phyre_bench.cache import build_cache
from phyre_bench.taskset import load_tasks
from phyre_ros.graph import DEFAULT_CONFIG, Graph, client_node
from phyre_ros.launch import load_graph_config, ros_environment
from ros_glue import convert
from search_node.search import SearchConfig, select_tasks

pytestmark = pytest.mark.slow  # real node processes

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "my_forward_model"
PROJECT = ("phyre_ros", "ros_glue", "phyre_models", "phyre_bench", "phyre_learning", "search_node",
           "fwd_model_node", "phyre_sim_node", "classifier_node")
# Run first in the example's process: every package of this project is unimportable.
BLOCKED_START = f"""
import runpy, sys
class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {PROJECT!r}:
            raise ImportError(name + " is blocked: the example must not import this project")
sys.meta_path.insert(0, Blocker())
sys.argv[0] = "my_forward_model.node"
runpy.run_module("my_forward_model.node", run_name="__main__", alter_sys=True)
"""
MODEL = "constant_velocity"


def _env(domain: int) -> dict:
    """What a user exports next to a running `phyre-ros launch`: the graph's domain, its discovery
    range and its Fast DDS profile, and the example on PYTHONPATH (no pip install)."""
    return ros_environment(domain, base=dict(os.environ, PYTHONPATH=str(EXAMPLE),
                                             PYTHONUNBUFFERED="1"))


def _start(command: list[str], domain: int, log: Path) -> subprocess.Popen:
    with open(log, "w") as out:
        # cwd: the example's folder, where this project is not importable from the working dir
        return subprocess.Popen(command, cwd=EXAMPLE, env=_env(domain), stdout=out,
                                stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _wait_for_rollout(node, proc, log: Path, name="/my_fwd/rollout"):
    from phyre_msgs.srv import Rollout
    from ros_glue.services import open_client
    client = open_client(node, Rollout, name)
    for _ in range(60):
        if client.wait_for_service(timeout_sec=1.0):
            return client
        assert proc.poll() is None, f"the example exited: {log.read_text()}"
    raise AssertionError(f"{name} did not appear: {log.read_text()}")


def _moving_ball_request(encoding="raw", size=64, tau=3, tau_prime=4, k=2):
    """K copies of one scene: a static black floor and a red ball moving (+4, +2) px a second."""
    from phyre_msgs.srv import Rollout
    rows, cols = np.indices((size, size))
    context = np.zeros((tau, size, size), np.uint8)
    states = np.zeros((tau, 2, 14), np.float32)
    context[:, :2] = 6
    states[:, 0, [5, 13]] = 1  # a black bar ...
    states[:, 0, :4] = 0.5, 1 / size, 0, 1  # ... along the floor
    for t in range(tau):
        x, y = 10 + 4 * t, 20 + 2 * t
        context[t][(cols + 0.5 - x) ** 2 + (rows + 0.5 - y) ** 2 <= 9] = 1
        states[t, 1, :4] = x / size, y / size, 0, 6 / size
        states[t, 1, [4, 8]] = 1  # a red ball
    frames = np.repeat(context[None], k, axis=0)
    req = Rollout.Request(task_id="00000:000", actions=[0.5] * (3 * k),
                          context=convert.frames_to_msg(frames, encoding), tau_prime=tau_prime,
                          states=[convert.states_to_msg(states) for _ in range(k)])
    return req, context


def test_example_imports_nothing_of_the_project_and_answers_the_contract(tmp_path):
    from domain_coordinator import domain_id

    from ros_glue.services import call
    log = tmp_path / "my_fwd.log"
    with domain_id() as domain, client_node(domain, "byom_test") as node:
        proc = _start([sys.executable, "-c", BLOCKED_START, "--ros-args", "-r", "__node:=my_fwd"],
                      domain, log)
        try:
            client = _wait_for_rollout(node, proc, log)
            req, context = _moving_ball_request()
            res = call(client, req, 30)
            assert res.success, res.message
            assert (res.model, res.model_version) == (MODEL, "0.1.0")
            assert res.predicted.encoding == "raw" and len(res.latents) == 0 \
                and len(res.latent_shape) == 0
            predicted = convert.frames_from_msg(res.predicted, (2, 4))
            assert predicted.shape == (2, 4, 64, 64)
            # the ball goes on at its last displacement; the floor stays where it was
            r0, c0 = np.nonzero(context[-1] == 1)
            for t in range(4):
                r, c = np.nonzero(predicted[0, t] == 1)
                assert len(r) == len(r0)
                assert (r.mean() - r0.mean(), c.mean() - c0.mean()) == pytest.approx((2 * (t + 1),
                                                                                      4 * (t + 1)))
                assert (predicted[0, t] == 6).sum() == (context[-1] == 6).sum()
            np.testing.assert_array_equal(predicted[0], predicted[1])
            # only the rollouts asked for
            req.only_frames_for, req.frames_for = True, [1]
            res = call(client, req, 30)
            assert res.success and convert.frames_from_msg(res.predicted).shape == (4, 64, 64)
            # malformed requests: one-line reasons, and the node keeps serving
            bad = []
            zstd, _ = _moving_ball_request("zstd")
            bad.append((zstd, "context_encoding"))
            few_states, _ = _moving_ball_request()
            few_states.states = few_states.states[:1]
            bad.append((few_states, "object-state entries"))
            far, _ = _moving_ball_request(tau_prime=21)
            bad.append((far, "above this node's limit"))
            nan, _ = _moving_ball_request()
            nan.actions = [float("nan")] * 6
            bad.append((nan, "NaN"))
            ragged, _ = _moving_ball_request()
            ragged.actions = [0.5] * 12
            bad.append((ragged, "6 context frames for 4 actions"))
            for request, reason in bad:
                res = call(client, request, 30)
                assert not res.success and reason in res.message and "\n" not in res.message
            assert call(client, _moving_ball_request()[0], 30).success
            assert proc.poll() is None
        finally:
            _stop(proc)
    assert "is blocked" not in log.read_text()


def test_example_serves_an_evaluation_of_the_real_graph(tmp_path):
    from domain_coordinator import domain_id

    from phyre_msgs.action import Evaluate
    from phyre_ros.offline import fpa_table, read_records
    ids = select_tasks(SearchConfig(tasks_per_template=1), list(load_tasks()))[:2]
    cache_path = tmp_path / "cache.npz"
    build_cache(ids, 100, workers=1, work_dir=tmp_path / "work", progress=False).save(cache_path)
    specs = load_graph_config(DEFAULT_CONFIG, {"search": {"cache": str(cache_path), "batch": 8,
                                                          "record_frames": "all"}})
    log = tmp_path / "my_fwd.log"
    with domain_id() as domain, Graph(tmp_path / "graph", specs, domain) as graph:
        # as the README says: start the node, then point the search node at it
        proc = _start([sys.executable, "-m", "my_forward_model.node", "--ros-args", "-r",
                       "__node:=my_fwd"], domain, log)
        try:
            _wait_for_rollout(graph.node, proc, log)
            point = subprocess.run([sys.executable, "-m", "my_forward_model.point", "my_fwd"],
                                   cwd=EXAMPLE, env=_env(domain), capture_output=True, text=True,
                                   timeout=60)
            assert point.returncode == 0, point.stderr
            goal = Evaluate.Goal(setup="ball_within_template", fold=0, tasks=ids, k=20, tau=3,
                                 tau_prime=5, out_dir=str(tmp_path / "run"))
            result = graph.evaluate(goal, timeout=600)
            assert result.success, result.message
            assert proc.poll() is None
        finally:
            _stop(proc)
    mcap = tmp_path / "run" / "rollouts.mcap"
    records = list(read_records(mcap))
    assert records and {(r.model, r.model_version) for r in records} == {(MODEL, "0.1.0")}
    for rec in records:
        context = convert.frames_from_msg(rec.context)
        assert context.shape == (3, 256, 256)
        assert convert.frames_from_msg(rec.predicted).shape == (5, 256, 256)
        assert len(rec.latents) == 0
    table = fpa_table(mcap)
    assert set(table["per_model"]) == {MODEL} and 0 <= table["per_model"][MODEL] <= 100
    print(f"FPA of {MODEL}: {table['per_model'][MODEL]:.2f} % over {table['rollouts']} rollouts "
          f"(no motion {table['no_motion_mean']:.2f} %)")
