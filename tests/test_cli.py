"""The phyre-ros command line, run as a real process."""
import json
import os
import subprocess
import sys

import pytest

from phyre_bench.taskset import load_tasks

TASK = sorted(load_tasks())[0]


def run(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "phyre_ros.cli", *args], capture_output=True,
                          text=True)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_tasks_json_lists_ids_and_describe():
    ids = json.loads(run("tasks", "--json").stdout)
    # Every task, by template and then instance number (00023's numbers pass 999: '00023:1007'
    # comes after '00023:119').
    assert ids == sorted(load_tasks(), key=lambda t: (t.split(":")[0], int(t.split(":")[1])))
    assert len(ids) == len(load_tasks()) > 2400
    out = run("tasks", "--describe", TASK).stdout
    assert "green" in out and "make the green" in out


def test_simulate_json_status_and_features(tmp_path):
    gif = tmp_path / "roll.gif"
    out = json.loads(run("simulate", "--task", TASK, "--action", "0.5", "0.9", "0.3", "--json",
                         "--gif", str(gif)).stdout)
    assert out["status"] in ("SOLVED", "NOT_SOLVED")
    n = len(load_tasks()[TASK].objects) + 1
    assert len(out["features"]) >= 1 and all(len(f) == n and len(f[0]) == 14
                                             for f in out["features"])
    assert gif.read_bytes()[:3] == b"GIF"


def test_render_png(tmp_path):
    png = tmp_path / "scene.png"
    run("render", "--task", TASK, "--action", "0.5", "0.9", "0.3", "--png", str(png))
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args,fragment", [
    (["simulate", "--task", "99999:000", "--action", "0.5", "0.5", "0.5"], "unknown task"),
    (["render", "--task", TASK, "--action", "0.5", "0.5", "2", "--png", "/tmp/x.png"], "[0, 1]"),
    (["simulate", "--task", TASK, "--action", "-1", "0.5", "0.5"], "[0, 1]"),
    (["render", "--task", TASK, "--action", "0", "0", "1", "--png", "/tmp/x.png"], "invalid"),
    (["tasks", "--describe", ""], "unknown task"),
    (["launch", "--fold", "-1", "--out", "/tmp/x"], "--fold"),
    (["launch", "--tasks-per-template", "-1", "--out", "/tmp/x"], "--tasks-per-template"),
    (["launch", "--config", "/etc/passwd", "--out", "/tmp/x"], "not a graph config"),
    (["eval", "--agent", "rand", "--setup", "ball_within_template", "--folds", "12", "--out",
      "/tmp/x"], "fold"),
    (["cache", "build", "--tasks", "nonsense", "--n-actions", "5"], "matches no task"),
    (["launch", "--k", "0", "--out", "/tmp/x"], "--k"),
    (["fpa", "/nonexistent/rollouts.mcap"], "no MCAP log"),
    (["replay", "/nonexistent/rollouts.mcap", "--out", "/tmp/x"], "no MCAP log"),
    (["swap", "7"], "nothing to swap"),
    (["swap", "7", "--fwd", ":x.pt"], "names no model"),
    (["swap", "999", "--fwd", "static"], "0 to 232"),
    (["swap", "/nonexistent", "--fwd", "static"], "graph.json"),
    (["swap", "7", "--fwd", "static", "--wait", "0"], "--wait"),
    (["launch", "--tasks-per-template", "1", "--k", "5", "--out", "/proc/no/such/dir"],
     "No such file or directory"),  # the real cause, not the domain reservation's
    (["launch", "--k", "5", "--actions", "random:3", "--out", "/tmp/x"], "--actions"),
])
def test_bad_input_gives_one_line_and_nonzero_exit(args, fragment):
    proc = run(*args, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0]


def test_simulate_invalid_action_reports_invalid():
    out = json.loads(run("simulate", "--task", TASK, "--action", "0", "0", "1", "--json").stdout)
    assert out["status"] == "INVALID" and out["features"] == [] and "scene" in out["reason"]


def test_swap_refuses_the_graph_json_of_a_launch_that_has_ended(tmp_path):
    ended = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True, check=True)
    (tmp_path / "graph.json").write_text(json.dumps({
        "domain_id": 7, "launcher_pid": int(ended.stdout), "nodes": []}))
    proc = run("swap", str(tmp_path), "--fwd", "static", check=False)
    assert proc.returncode == 2 and "has ended" in proc.stderr


def test_swap_finds_no_graph_in_an_empty_domain():
    from domain_coordinator import domain_id
    with domain_id() as domain:  # a domain no other test's graph uses
        proc = run("swap", str(domain), "--classifier", "touch", "--wait", "1", check=False)
    assert proc.returncode == 2
    assert f"no node /classifier in ROS domain {domain} within 1 s" in proc.stderr


@pytest.mark.slow  # starts nodes
@pytest.mark.parametrize("model, reason", [
    ("nope", "ValueError: unknown forward model 'nope'"),
    ("in:checkpoints", "no checkpoint at checkpoints/checkpoint.pt"),
])
def test_a_node_that_cannot_start_stops_the_launch_with_its_own_reason(tmp_path, model, reason):
    proc = subprocess.run([sys.executable, "-m", "phyre_ros.cli", "launch", "--tasks", TASK,
                           "--k", "5", "--fwd", model, "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=90)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "the fwd node failed to start" in lines[-1] and reason in lines[-1]


@pytest.mark.parametrize("path", ["/etc/passwd", "/dev/null"])
def test_a_file_that_is_not_an_action_cache_is_named_so(path):
    proc = run("eval", "--agent", "rand", "--setup", "ball_within_template", "--folds", "0",
               "--cache", path, "--out", "/tmp/phyre_never_written", check=False)
    assert proc.returncode == 2 and f"{path} is not an action cache" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_task_set_option_reaches_every_module():
    # `phyre-ros --task-set OTHER` starts the command again with PHYRE_ROS_TASK_SET set, so it
    # lists the other set's tasks, not the default set's.
    from phyre_bench.constants import DEFAULT_TASK_SET, TASK_SETS, task_set_dir
    other_set = next(name for name in TASK_SETS if name != DEFAULT_TASK_SET)
    other = load_tasks(task_set_dir(other_set) / "tasks.json.gz")
    default = load_tasks(task_set_dir(DEFAULT_TASK_SET) / "tasks.json.gz")
    env = {k: v for k, v in os.environ.items() if k != "PHYRE_ROS_TASK_SET"}
    out = subprocess.run([sys.executable, "-m", "phyre_ros.cli", "--task-set", other_set, "tasks"],
                         capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == list(other) and other
    plain = subprocess.run([sys.executable, "-m", "phyre_ros.cli", "tasks"], env=env,
                           capture_output=True, text=True, timeout=120)
    assert plain.stdout.split() == list(default) and set(other) != set(default)


def test_an_unknown_task_set_is_refused_in_one_line():
    for argv, env in ((["--task-set", "nope", "tasks"], {}), (["tasks"], {"PHYRE_ROS_TASK_SET": "nope"})):
        out = subprocess.run([sys.executable, "-m", "phyre_ros.cli", *argv],
                             env={**os.environ, **env}, capture_output=True, text=True, timeout=120)
        assert out.returncode == 2
        assert "nope" in out.stderr.splitlines()[-1] and "Traceback" not in out.stderr


def test_checkpoints_list_marks_those_of_another_task_set_stale():
    from phyre_bench.constants import TASK_SETS
    from phyre_learning.checkpoints import read_manifest
    manifest = read_manifest()
    for task_set in TASK_SETS:
        out = subprocess.run([sys.executable, "-m", "phyre_ros.cli", "--task-set", task_set,
                              "checkpoints", "list"], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        lines = out.stdout.splitlines()
        assert [line.split(":")[0] for line in lines] == list(manifest)
        for line, entry in zip(lines, manifest.values()):
            assert ("stale" in line) == (entry["task_set"] != task_set), line
