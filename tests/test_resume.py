"""A long `phyre-ros launch` that is killed (kill -9 of the launcher) goes on, when started again,
from what it recorded: no finished task is redone, no rollout duplicated, the MCAP stays valid and
the report equals an uninterrupted run's."""
import collections
import json
import os
import signal
import subprocess
import sys

import pytest

from phyre_bench.cache import build_cache
from phyre_bench.taskset import load_tasks
from search_node.search import SearchConfig, select_tasks

from .waiting import until

pytestmark = pytest.mark.slow  # real node processes


def _launch(out, tasks, cache):
    return [sys.executable, "-m", "phyre_ros.cli", "launch", "--tasks", ",".join(tasks),
            "--k", "60", "--tau", "1", "--tau-prime", "4", "--cache", str(cache), "--out", str(out)]


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        try:
            with open(f"/proc/{entry}/stat") as f:
                if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                    found.append(int(entry))
        except (OSError, ValueError, IndexError):
            continue
    return found


def _rollouts(path):
    from mcap.reader import make_reader

    from phyre_ros.offline import read_records
    with open(path, "rb") as f:
        make_reader(f).get_summary()  # a finished, indexed MCAP, not just a readable prefix
    return collections.Counter((r.task_id, tuple(r.action), r.score) for r in read_records(path))


def test_a_killed_launch_resumes_where_it_stopped(tmp_path):
    tasks = select_tasks(SearchConfig(tasks_per_template=1), list(load_tasks()))[:12]
    cache = tmp_path / "cache.npz"
    build_cache(tasks, 60, workers=1, work_dir=tmp_path / "work", progress=False).save(cache)
    whole_run = subprocess.run(_launch(tmp_path / "whole", tasks, cache), check=True,
                               capture_output=True, text=True, timeout=300)

    out = tmp_path / "killed"
    launcher = subprocess.Popen(_launch(out, tasks, cache), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    progress = out / "progress.jsonl"
    try:
        until(lambda: progress.exists() and len(progress.read_text().splitlines()) >= 3, 240,
              "no task finished")
    finally:
        launcher.send_signal(signal.SIGKILL)
        launcher.wait()
    until(lambda: not _children(launcher.pid), 30, "the nodes outlived their launcher")
    assert not (out / "report.json").exists()

    subprocess.run(_launch(out, tasks, cache), check=True, capture_output=True, timeout=300)
    resumed = [line for line in (out / "logs" / "search.log").read_text().splitlines()
               if "resuming" in line]
    assert resumed and " 0 tasks done" not in resumed[-1]
    whole = json.loads((tmp_path / "whole" / "report.json").read_text())
    again = json.loads((out / "report.json").read_text())
    assert again["attempts"] == whole["attempts"] and again["auccess"] == whole["auccess"]
    # each launch's report says how fast the machine was beside it, and so does its summary
    for report in (whole, again):
        reference = report["speed_reference"]
        assert reference["matmul_gflops_before"] > 0 and reference["matmul_gflops_after"] > 0
    assert "this machine's speed beside the run" in whole_run.stdout
    rollouts = _rollouts(out / "rollouts.mcap")
    assert rollouts == _rollouts(tmp_path / "whole" / "rollouts.mcap")
    assert max(rollouts.values()) == 1
    finished = [json.loads(line)["task_id"] for line in progress.read_text().splitlines()[1:]]
    assert sorted(finished) == sorted(tasks)  # each task finished once


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        children = _children(todo.pop())
        found.update(children)
        todo += children
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_launch_stops_cleanly_and_resumes(tmp_path, sig):
    """Ctrl-C or SIGTERM of `phyre-ros launch`: one line saying where the run stands, exit 130,
    every node gone, the log closed with its summary; the same command then finishes the run."""
    tasks = select_tasks(SearchConfig(tasks_per_template=1), list(load_tasks()))[:12]
    cache = tmp_path / "cache.npz"
    build_cache(tasks, 60, workers=1, work_dir=tmp_path / "work", progress=False).save(cache)
    out = tmp_path / "run"
    # SIGINT as from a terminal: a test run started in the background passes it on ignored.
    launcher = subprocess.Popen(_launch(out, tasks, cache), stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    progress = out / "progress.jsonl"
    try:
        until(lambda: progress.exists() and len(progress.read_text().splitlines()) >= 3, 240,
              "no task finished")
        nodes = _descendants(launcher.pid)
        launcher.send_signal(sig)
        _, err = launcher.communicate(timeout=60)
    finally:
        launcher.kill()
    assert launcher.returncode == 130
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and "tasks; the log is in" in lines[0] and "Traceback" not in err
    assert nodes and not any(_alive(pid) for pid in nodes)
    done_before = len(progress.read_text().splitlines()) - 1
    assert 0 < done_before < len(tasks)
    partial = json.loads((out / "partial.json").read_text())  # what it finished, scored
    assert partial["partial"] and partial["num_tasks"] == done_before
    assert str(out / "partial.json") in lines[0] and not (out / "report.json").exists()
    _rollouts(out / "rollouts.mcap")  # closed with its summary
    subprocess.run(_launch(out, tasks, cache), check=True, capture_output=True, timeout=300)
    finished = [json.loads(line)["task_id"] for line in progress.read_text().splitlines()[1:]]
    assert sorted(finished) == sorted(tasks)
