"""00006: make the green ball touch the blue jar. An upside-down blue jar (scale .15, turned 180 degrees)
hangs near the top centre over a 20 %-wide hole in a two-piece static shelf at .3-.6 of the height; the
green ball rests on the shelf beside the hole, and a long static bar tilted 10 degrees lies along the
bottom. The jar stays at the horizontal centre and only holes wide open below it are kept; the jar's top
is at 95 % of the height and the bottom bar rises to the right (the spec gives neither).
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

HOLE_WIDTH = 0.2


@template("00006", SearchParams(exclude_trivial=True, diversify=True),
          ball_left=np.linspace(0.2, 0.8, 20), hole_left=np.linspace(0.2, 0.8, 20),
          shelf_y=np.linspace(0.3, 0.6, 16))
def build(C, ball_left, hole_left, shelf_y):
    hole_l, hole_r = hole_left * C.width, (hole_left + HOLE_WIDTH) * C.width
    if hole_r >= C.width - 1:
        raise Skip("no room for the right shelf piece")
    jar = C.add("dynamic jar", 0.15, angle=180, center_x=C.width / 2, top=0.95 * C.height)
    if not (hole_l < jar.left and jar.right < hole_r):
        raise Skip("the jar does not fit over the hole")
    left = C.add("static bar", hole_left, left=0, top=shelf_y * C.height)
    C.add("static bar", 1 - hole_left - HOLE_WIDTH, right=C.width, top=shelf_y * C.height)
    ball = C.add("dynamic ball", 0.1, left=ball_left * C.width, bottom=left.top)
    if not (ball.right <= hole_l or ball.left >= hole_r):
        raise Skip("the ball is over the hole")
    C.add("static bar", 1.1, angle=10, center_x=C.width / 2, bottom=0)
    C.set_goal(ball, jar)
