"""00004: the green ball touches the blue beam. A beam balance: a full-width static shelf at 10–60 %
height carries a static ball fulcrum with the blue beam balanced on it; the green ball drops onto
the beam from 90 % height (its bottom). Two vertical static guards (a fifth of the width long) hang
0.15 of the width outside the beam's ends, their tops 0.15 of the height below the ball; where they
would reach below the shelf, both stand on it. Skipped: balls wholly beside the beam, or below the
shelf."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

GUARD_OFFSET = 0.15  # of the scene's width outside the beam's ends, and of its height below the ball


@template("00004", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          task_set="phyre", bar_y=np.linspace(0.1, 0.6, 12), ball_x=np.linspace(0.2, 0.8, 14),
          bar_center=np.linspace(0.25, 0.65, 5), bar_scale=np.linspace(0.3, 0.45, 8))
def build(C, bar_y, ball_x, bar_center, bar_scale):
    shelf = C.add("static bar", 1.0, bottom=bar_y * C.height, left=0)
    fulcrum = C.add("static ball", 0.1, bottom=shelf.top, center_x=bar_center * C.width)
    beam = C.add("dynamic bar", bar_scale, center_x=bar_center * C.width, bottom=fulcrum.top)
    ball = C.add("dynamic ball", 0.1, center_x=ball_x * C.width, bottom=0.9 * C.height)
    guard_top = ball.bottom - GUARD_OFFSET * C.height
    left_guard = C.add("static bar", 0.2, angle=90, left=beam.left - GUARD_OFFSET * C.width,
                       top=guard_top)
    right_guard = C.add("static bar", 0.2, angle=90, right=beam.right + GUARD_OFFSET * C.width,
                        top=guard_top)
    if ball.bottom < shelf.top:
        raise Skip("the ball starts below the shelf")
    if ball.right < beam.left or ball.left > beam.right:
        raise Skip("the ball is wholly beside the beam")
    if left_guard.bottom < shelf.top:
        left_guard.set(bottom=shelf.top)
        right_guard.set(bottom=shelf.top)
    C.set_goal(ball, beam)
