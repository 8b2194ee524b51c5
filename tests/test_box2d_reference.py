"""The Box2D cross-check: PHYRE's engine settings on our scenes, and the agreement bench."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from phyre_bench import box2d_reference as box2d
from phyre_bench.cache import ActionCache
from phyre_bench.constants import INVALID, NOT_SOLVED, SOLVED
from phyre_bench.taskset import load_tasks
from phyre_bench.world import Physics

ROOT = Path(__file__).resolve().parents[1]
GRAVITY_PX = 9.8 * box2d.PIXELS_PER_METRE  # px/s²


def test_box2d_integrates_as_semi_implicit_euler():
    """Box2D moves a body with the velocity of the same step: after n steps from rest a falling
    body has covered g·dt²·n(n+1)/2 (Chipmunk's order would give n(n−1)/2)."""
    steps = 60
    expected = GRAVITY_PX * box2d.TIME_STEP ** 2 * steps * (steps + 1) / 2
    ours_order = GRAVITY_PX * box2d.TIME_STEP ** 2 * steps * (steps - 1) / 2
    fall = box2d.free_fall(steps)
    assert fall["box2d_px"] == pytest.approx(expected, abs=0.01)
    assert fall["ours_px"] == pytest.approx(ours_order, abs=0.01)
    # Reported one position update ahead, our engine falls as far as Box2D.
    ahead = box2d.free_fall(steps, Physics(read_ahead=True))
    assert ahead["ours_px"] == pytest.approx(fall["box2d_px"], abs=0.01)


def test_box2d_statuses_follow_the_actions():
    """Invalid actions are not simulated; most actions our engine solves, Box2D solves too."""
    tasks, cache = load_tasks(), ActionCache.load()
    solved = agreed = 0
    for task_id in sorted(tasks)[::250]:
        statuses = cache.statuses_for(task_id)
        invalid = statuses.tolist().index(INVALID)
        assert box2d.simulate_status(tasks[task_id], cache.actions[invalid]) == (INVALID, 0)
        for index in [i for i, s in enumerate(statuses) if s == SOLVED][:3]:
            status, steps = box2d.simulate_status(tasks[task_id], cache.actions[index])
            assert status in (SOLVED, NOT_SOLVED)
            assert status == NOT_SOLVED or steps >= 180
            solved += 1
            agreed += status == SOLVED
    assert solved >= 20 and agreed / solved > 0.6


def run_bench(tmp_path, *args):
    out = tmp_path / "agreement.json"
    subprocess.run([sys.executable, "bench/box2d_agreement.py", *args, "--workers", "2",
                    "--out", str(out)], cwd=ROOT, check=True, timeout=300, capture_output=True)
    return json.loads(out.read_text())


def test_the_agreement_bench_measures_the_shipped_physics(tmp_path):
    report = run_bench(tmp_path, "--per-template", "2", "--random", "2", "--candidates", "60",
                       "--no-action-tasks", "50")
    result = report["variants"]["shipped"]
    overall = result["overall"]
    counts = overall["counts"]
    assert counts["solving"] == counts["failing"] and 20 <= counts["solving"] <= 50
    assert counts["random"] == 50 and counts["no_action"] == 50
    assert len(result["per_template"]) == 25
    # Far from chance, far from perfect: the bench measures, it does not assume.
    assert 0.6 < overall["solved_recall"] and 0.9 < overall["fail_recall"]
    assert 0.9 < overall["no_action_agreement"] <= 1.0
    assert report["free_fall"]["box2d_px"] > report["free_fall"]["ours_px"]
    assert report["command"].startswith("python bench/box2d_agreement.py --per-template 2")
    share = result["knife_edge_share"]
    assert (share is None) == (result["disagreements"] == 0) and (share is None or 0 <= share <= 1)


def test_the_sweep_measures_every_change_on_the_same_candidates(tmp_path):
    report = run_bench(tmp_path, "--sweep", "--per-template", "1", "--random", "2",
                       "--candidates", "12", "--no-action-tasks", "10")
    names = list(report["variants"])
    assert names[0] == "shipped" and names[-1] == "box2d_like"
    changed = [n for n in names[1:-1]]
    assert len(changed) == 5 and any(n.startswith("bounce_threshold=") for n in changed)
    assert report["variants"]["box2d_like"]["physics"]["bounce_threshold"] == 6.0
    for result in report["variants"].values():
        assert result["overall"]["counts"]["random"] == 50


def test_a_bad_physics_is_refused_with_the_fields_named():
    proc = subprocess.run([sys.executable, "bench/box2d_agreement.py", "--physics", "gravity=1"],
                          cwd=ROOT, timeout=60, capture_output=True, text=True)
    assert proc.returncode == 2 and "bounce_threshold" in proc.stderr
