"""`phyre-ros swap` on a running `phyre-ros launch`: the launch says where its graph is (its ROS
domain on stdout, OUT/graph.json), two swaps from the command line change the forward model during
one run, and the MCAP names the model of every rollout."""
import itertools
import json
import subprocess
import sys

import pytest

from .waiting import until

pytestmark = pytest.mark.slow  # real node processes


def _cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "phyre_ros.cli", *args], capture_output=True,
                          text=True, timeout=180, **kwargs)


def _tasks_done(out) -> int:
    progress = out / "progress.jsonl"
    return len(progress.read_text().splitlines()) - 1 if progress.exists() else 0  # a header line


def test_two_swaps_from_the_command_line_during_one_launch(tmp_path):
    from phyre_ros.offline import read_records
    # 200 tasks (the shipped cache has them): oracle + touch rank about 10 a second on 2 cores,
    # long enough for two swaps, each a process that starts and finds the graph in about 1.5 s.
    out = tmp_path / "run"
    launch = subprocess.Popen(
        [sys.executable, "-m", "phyre_ros.cli", "launch", "--tasks-per-template", "8", "--k",
         "100", "--tau", "1", "--tau-prime", "4", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        announced = launch.stdout.readline()  # printed once the graph is up
        graph = json.loads((out / "graph.json").read_text())
        assert f"ROS domain {graph['domain_id']} " in announced
        assert {(n["name"], n["kind"]) for n in graph["nodes"]} == {
            ("sim", "sim"), ("fwd", "fwd"), ("classifier", "classifier"), ("search", "search")}
        models = {n["name"]: n.get("model") for n in graph["nodes"]}
        assert (models["fwd"], models["classifier"]) == ("oracle", "touch")

        until(lambda: _tasks_done(out) >= 1, 240, "no task finished")
        first = _cli("swap", str(out), "--fwd", "static")
        assert first.returncode == 0, first.stderr
        assert "/fwd" in first.stdout and "now serves static" in first.stdout
        now = {n["name"]: n.get("model") for n in json.loads((out / "graph.json").read_text())["nodes"]}
        assert now["fwd"] == "static"  # swap keeps graph.json current
        # Two more tasks end after the swap: the later one was rolled out by static, at least in
        # part (a stage holds two batches in flight; a task is several batches).
        swapped_at = _tasks_done(out)
        until(lambda: _tasks_done(out) >= swapped_at + 2, 240, "no task finished after the swap")
        second = _cli("swap", str(graph["domain_id"]), "--fwd", "oracle")
        assert second.returncode == 0, second.stderr
        assert "now serves oracle" in second.stdout
        rest = launch.communicate(timeout=300)[0]
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.wait()
    assert launch.returncode == 0 and "AUCCESS" in rest
    assert not (out / "graph.json").exists()  # the graph is gone, and so is its description
    served = [r.model for r in read_records(out / "rollouts.mcap")]
    assert [model for model, _ in itertools.groupby(served)] == ["oracle", "static", "oracle"]
    # After the run, no graph answers from its directory.
    after = _cli("swap", str(out), "--fwd", "static")
    assert after.returncode == 2 and "graph.json" in after.stderr
