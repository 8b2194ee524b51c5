"""00006: the green ball touches the blue jar. An upside-down jar hangs centred near the top: placed
upright with its top at 95 % height, then turned 180° about its base's centre. Below it a static
shelf at 30–60 % height (its bottom) has a hole a fifth of the width wide; the ball lies on the
shelf, its left edge at ball_left. A long static bar, tilted 10°, runs from the bottom-left corner.
Skipped: jars not wholly over the hole, and balls whose centre is over it."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

HOLE = 0.2  # of the scene's width


@template("00006", SearchParams(exclude_trivial=True, diversify=True), task_set="phyre",
          ball_left=np.linspace(0.2, 0.8, 20), hole_left=np.linspace(0.2, 0.8, 20),
          bar_height=np.linspace(0.3, 0.6, 16))
def build(C, ball_left, hole_left, bar_height):
    jar = C.add("dynamic jar", 0.15, center_x=0.5 * C.width, top=0.95 * C.height)
    jar.set(angle=180)  # after placing it: turned about its base's centre, the origin
    left_shelf = C.add("static bar", hole_left, left=0, bottom=bar_height * C.height)
    hole_right = hole_left + HOLE
    if hole_right >= 1.0:
        raise Skip("the hole reaches the right wall")
    right_shelf = C.add("static bar", 1.0 - hole_right, right=C.width,
                        bottom=bar_height * C.height)
    ball = C.add("dynamic ball", 0.1, bottom=right_shelf.top, left=ball_left * C.width)
    if jar.left < left_shelf.right or jar.right > right_shelf.left:
        raise Skip("the jar is not over the hole")
    if left_shelf.right < ball.left + (ball.right - ball.left) / 2 < right_shelf.left:
        raise Skip("the ball's centre is over the hole")
    C.add("static bar", 2.0, left=0, bottom=-2, angle=10)
    C.set_goal(ball, jar)
