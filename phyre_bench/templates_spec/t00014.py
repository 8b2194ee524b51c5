"""00014: the green ball touches the purple bar (the far half of the floor). The floor is two halves,
black under the ball and purple on the other side; a static vertical divider (length .7) hangs from
the ceiling at mid-width, leaving a 30 % gap at the bottom. The green ball (scale .05–.15) hangs
with its centre at x = hole_left of the width from its side wall (mirrored for side "right") and
its bottom at 30–70 % height; a short static post (length .75 * hole_left) stands on the floor
under the ball's inner edge, so the falling ball is knocked towards its own wall. Get it under the
divider.
"""
import numpy as np

from phyre_bench.creator import SearchParams, template


@template("00014", SearchParams(exclude_trivial=True, diversify=True, max_search=640),
          hole_left=np.linspace(0.1, 0.3, 8), height=np.linspace(0.3, 0.7, 8),
          ball_scale=np.linspace(0.05, 0.15, 5), side=["left", "right"])
def build(C, hole_left, height, ball_scale, side):
    left_half = C.add("static bar", 0.5, left=0, bottom=0)
    right_half = C.add("static bar", 0.5, left=C.width / 2, bottom=0)
    C.add("static bar", 0.7, angle=90, center_x=C.width / 2, top=C.height)
    x = hole_left * C.width if side == "left" else C.width - hole_left * C.width
    post = C.add("static bar", 0.75 * hole_left, angle=90, bottom=left_half.top)
    ball = C.add("dynamic ball", ball_scale, center_x=x, bottom=height * C.height)
    post.set(center_x=ball.right if side == "left" else ball.left)
    C.set_goal(ball, right_half if side == "left" else left_half)
