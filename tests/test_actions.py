"""Tier-B action rules (spec §3.1, §3.3) on hand-built scenes."""
import numpy as np
import pytest

from phyre_bench import actions as act
from phyre_bench.constants import INVALID
from phyre_bench.world import check_action, simulate, valid_mask


def empty_scene(C):
    ball = C.add("dynamic ball", 0.1, center_x=40, bottom=0)
    target = C.add("static bar", 0.1, angle=90, center_x=230, bottom=0)
    C.set_goal(ball, target)


def test_mapping_to_pixels():
    px = act.to_pixels([[0, 0, 0], [1, 1, 1], [0.5, 0.2, 0.5]])
    np.testing.assert_allclose(px, [[0, 0, 2], [255, 255, 32], [127.5, 51, 17]])


@pytest.mark.parametrize("action,reason", [
    ([-0.01, 0.5, 0.5], "[0, 1]"),
    ([0.5, 1.01, 0.5], "[0, 1]"),
    ([0.5, float("nan"), 0.5], "[0, 1]"),
    ([0.0, 0.5, 0.0], "inside the scene"),  # x_px = 0 < r = 2
    ([0.5, 0.999, 0.5], "inside the scene"),  # y_px + r > 256
])
def test_out_of_range_and_outside_scene_are_invalid(make_task, action, reason):
    result = simulate(make_task(empty_scene), action)
    assert result.status == INVALID and reason in result.reason
    assert result.steps == 0  # never simulated


def test_quantisation_truncates_centre_and_rounds_radius():
    pixels = np.array([[10.9, 20.2, 4.5], [10.1, 20.99, 4.49]])
    np.testing.assert_array_equal(act.quantise(pixels), [[10, 20, 5], [10, 20, 4]])


def test_ball_fitting_exactly_at_the_edge_is_valid(make_task):
    # r = 2 + 0.2*30 = 8 px, x_px = 8 exactly: fits, and touching the wall is allowed.
    ball, reason = check_action(make_task(empty_scene), [8 / 255, 0.5, 0.2])
    assert reason == "" and tuple(ball) == (8, 127, 8)


def boxed_scene(C):
    ball = C.add("dynamic ball", 0.1, center_x=40, bottom=0)
    bar = C.add("static bar", 0.4, center_x=128, bottom=100)  # x 76.8..179.2, y 100..105.12
    C.set_goal(ball, bar)


def test_occlusion_with_polygon_inside_and_near(make_task):
    task = make_task(boxed_scene)
    r_px = 10  # radius action 8/30
    a_r = (r_px - 2) / 30
    inside = [128 / 255, 102 / 255, a_r]
    near = [128 / 255, (105.12 + 9.5) / 255, a_r]  # 9.x px above the top edge < r
    clear = [128 / 255, (106 + 10) / 255, a_r]  # quantised centre 116 - 105.12 > 10
    assert not valid_mask(task, [inside, near]).any()
    assert valid_mask(task, [clear]).all()


def test_occlusion_with_circle_and_touching_allowed(make_task):
    task = make_task(boxed_scene)  # the green ball: centre (40, 12.5), r 12.5
    # radius 10, centre x = 40 + 22.5 = 62.5 -> truncated 62: distance 22 < 22.5 -> occludes
    a = [62.5 / 255, 12.5 / 255, 8 / 30]
    assert not valid_mask(task, [a]).any()
    b = [63 / 255, 12.5 / 255, 8 / 30]  # centre (63, 12): distance ~23.0 >= 22.5
    assert valid_mask(task, [b]).all()


def test_valid_mask_matches_single_checks(make_task):
    task = make_task(boxed_scene)
    rng = np.random.RandomState(3)
    actions = rng.rand(300, 3)
    mask = valid_mask(task, actions)
    singles = [check_action(task, a)[0] is not None for a in actions]
    assert list(mask) == singles and 0 < mask.sum() < 300
