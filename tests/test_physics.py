"""World constants, the solved rule (spec §1.3) and determinism."""
import hashlib
import subprocess
import sys

import numpy as np
import pytest

from phyre_bench.constants import GRAVITY, NOT_SOLVED, PIXELS_PER_METER, SOLVED, STEPS_FOR_SOLUTION
from phyre_bench.world import BOX2D_LIKE, SHIPPED_PHYSICS, Physics, run_world, simulate


def falling_ball(C):
    ball = C.add("dynamic ball", 0.1, center_x=128, center_y=240)
    target = C.add("static bar", 0.2, left=0, bottom=0)
    C.set_goal(ball, target)


def test_free_fall_matches_gravity_within_one_percent(make_task):
    task = make_task(falling_ball)
    result = simulate(task, None, features=True, max_steps=181)
    y = result.features[:, 0, 1] * 256  # centre height at t = 1/60, 1+1/60, 2+1/60 s
    # Second difference over 1 s steps is exactly g for constant acceleration.
    g = (y[2] - 2 * y[1] + y[0]) / 1.0 ** 2
    assert g == pytest.approx(GRAVITY, rel=0.01)
    assert abs(GRAVITY) == pytest.approx(9.8 * 6)


def resting_on_goal(C):
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    ball = C.add("dynamic ball", 0.1, center_x=128, bottom=floor.top)
    C.set_goal(ball, floor)


def test_resting_contact_is_solved_after_180_steps(make_task):
    full = simulate(make_task(resting_on_goal), None, early_stop=False)
    # Placed at zero distance, the contact appears within the first two steps; 180 steps later the
    # task is solved and the simulation stops.
    assert full.status == SOLVED and full.steps in (STEPS_FOR_SOLUTION, STEPS_FOR_SOLUTION + 1)
    early = simulate(make_task(resting_on_goal), None)
    # The ball falls asleep after 0.5 s; the outcome is known then.
    assert early.status == SOLVED and early.steps < STEPS_FOR_SOLUTION


def test_frames_start_after_the_first_step_and_unsolved_runs_give_17(make_task):
    def apart(C):
        ball = C.add("dynamic ball", 0.1, center_x=60, bottom=0)
        target = C.add("static bar", 0.1, angle=90, center_x=200, bottom=0)
        C.set_goal(ball, target)
    result = simulate(make_task(apart), None, frames=True, features=True)
    assert result.status == NOT_SOLVED
    assert result.frames.shape == (17, 256, 256) and result.frames.dtype == np.uint8
    assert result.features.shape == (17, 2, 14)


def test_touching_for_less_than_three_seconds_is_not_solved(make_task):
    # The ball lands on a short purple ledge tilted 30°, rolls off within ~1 s, and never returns.
    def roll_off(C):
        ledge = C.add("static bar", 0.15, angle=-30, left=100, bottom=120)
        ball = C.add("dynamic ball", 0.06, center_x=ledge.left + 6, bottom=ledge.top + 2)
        C.set_goal(ball, ledge)
    result = simulate(make_task(roll_off), None, frames=True)
    assert result.status == NOT_SOLVED
    green_rows = [np.argwhere(f == 2)[:, 0].min() for f in result.frames if (f == 2).any()]
    assert green_rows[-1] < 20  # it ended on the floor, far below the ledge


def two_balls(gap):
    def build(C):
        floor = C.add("static bar", 1.0, left=0, bottom=0)
        a = C.add("dynamic ball", 0.1, center_x=100, bottom=floor.top)
        b = C.add("dynamic ball", 0.1, left=a.right + gap, bottom=floor.top)
        C.set_goal(a, b)
    return build


@pytest.mark.parametrize("gap,expected", [(0.05, SOLVED), (0.3, NOT_SOLVED)])
def test_ball_ball_goal_uses_centre_distance_threshold(make_task, gap, expected):
    assert simulate(make_task(two_balls(gap)), None).status == expected


class ScriptedWorld:
    """Stands in for World in run_world: the goal holds on the scripted steps only."""

    def __init__(self, holds):
        self.holds, self.step_index = holds, -1

    def step(self):
        self.step_index += 1

    def goal_holds(self):
        return self.step_index < len(self.holds) and self.holds[self.step_index]

    def frozen(self):
        return False

    def damp_rotation(self, steps):
        pass


@pytest.mark.parametrize("holds,expected,steps", [
    ([True] * 180, SOLVED, 180),
    ([True] * 179, NOT_SOLVED, 1000),
    ([True] * 100 + [False] + [True] * 100, NOT_SOLVED, 1000),  # the streak resets
    ([False] * 5 + [True] * 179 + [False] + [True] * 180, SOLVED, 365),
    ([False] * 821 + [True] * 179, NOT_SOLVED, 1000),  # the 1000-step cap comes first
    ([False] * 820 + [True] * 180, SOLVED, 1000),
])
def test_solved_needs_180_consecutive_steps(holds, expected, steps):
    result = run_world(ScriptedWorld(holds))
    assert (result.status, result.steps) == (expected, steps)


def _digest(task_id, action):
    from phyre_bench.taskset import load_tasks
    r = simulate(load_tasks()[task_id], action, frames=True, features=True)
    return hashlib.sha256(r.frames.tobytes() + r.features.tobytes()
                          + bytes([r.status % 256])).hexdigest()


def test_simulation_is_bit_identical_across_processes():
    from phyre_bench.taskset import load_tasks
    task_id = sorted(load_tasks())[0]
    action = [0.31, 0.77, 0.4]
    here = _digest(task_id, action)
    code = (f"from tests.test_physics import _digest; print(_digest({task_id!r}, {action!r}))")
    outs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip() for _ in range(2)}
    assert outs == {here}


def dropped_ball(height):
    def build(C):
        floor = C.add("static bar", 1.0, left=0, bottom=0)
        ball = C.add("dynamic ball", 0.1, center_x=128, bottom=floor.top + height)
        C.set_goal(ball, floor)
    return build


def highest_rebound(task, physics) -> float:
    """Pixels the ball's bottom rises above the floor after it first lands (features at every step)."""
    result = simulate(task, None, features=True, stride=1, max_steps=400, early_stop=False,
                      physics=physics)
    y = result.features[:, 1, 1] * 256  # the ball (object 1)
    landed = int(np.argmax(np.diff(y) >= 0))  # the first step it stops falling
    return float(y[landed:].max() - y[landed])


@pytest.mark.parametrize("height,bounces_with_threshold", [(0.2, False), (40.0, True)])
def test_the_bounce_threshold_stops_only_slow_impacts(make_task, height, bounces_with_threshold):
    """Landing at about 5 px/s (a 0.2 px drop) or 69 px/s (40 px): without the threshold both bounce;
    with Box2D's 1 m/s threshold only the fast one does."""
    task = make_task(dropped_ball(height))
    assert highest_rebound(task, SHIPPED_PHYSICS) > 0.001
    rebound = highest_rebound(task, Physics(bounce_threshold=1.0 * PIXELS_PER_METER))
    assert (rebound > 0.001) == bounces_with_threshold


def test_the_shipped_physics_is_the_default():
    assert Physics() == SHIPPED_PHYSICS
    assert BOX2D_LIKE != SHIPPED_PHYSICS and BOX2D_LIKE.bounce_threshold == 6.0


def test_the_collision_bias_is_chipmunks_unless_given(make_task):
    """None keeps Chipmunk's own default (0.9 ** 60 in single precision); a value is the space's."""
    from pymunk._chipmunk import lib as chipmunk

    from phyre_bench.world import World
    task = make_task(dropped_ball(10.0))
    fresh = chipmunk.cpSpaceNew()
    default = chipmunk.cpSpaceGetCollisionBias(fresh)
    chipmunk.cpSpaceFree(fresh)
    assert chipmunk.cpSpaceGetCollisionBias(World(task).space) == default
    assert abs(default - 0.9 ** 60) < 1e-8
    assert chipmunk.cpSpaceGetCollisionBias(World(task, physics=Physics(collision_bias=0.8 ** 60)).space) \
        == 0.8 ** 60
