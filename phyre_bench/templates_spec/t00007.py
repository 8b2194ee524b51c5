"""00007: make the green ball touch the purple bar. A funnel: the small green ball (scale .05) starts at
the very top at x .4-.6 above two static bars (length .5) that slope inward from the side walls at 20-30
degrees with their tops at 90 % height; the floor is a purple pad (20 % of the width) at the left or right
end plus an 80 % static floor bar, with a short static lip on the floor bar next to the pad.
The lip's form is not in the spec: here it is a bar of length .05 lying on the floor bar against the pad
(a 5 px bump; a standing lip as tall as the ball made most tasks unsolvable by random actions).
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

LIP_SCALE = 0.05


@template("00007", SearchParams(exclude_trivial=True, diversify=True, max_search=400),
          ball_x=np.linspace(0.4, 0.6, 20), angle=np.linspace(20, 30, 10), side=["left", "right"])
def build(C, ball_x, angle, side):
    ball = C.add("dynamic ball", 0.05, center_x=ball_x * C.width, top=C.height)
    left_bar = C.add("static bar", 0.5, angle=-angle, left=0, top=0.9 * C.height)
    right_bar = C.add("static bar", 0.5, angle=angle, right=C.width, top=0.9 * C.height)
    if right_bar.left - left_bar.right <= ball.width:
        raise Skip("the gap between the funnel bars is narrower than the ball")
    if side == "left":
        pad = C.add("static bar", 0.2, left=0, bottom=0)
        C.add("static bar", 0.8, right=C.width, bottom=0)
        C.add("static bar", LIP_SCALE, left=pad.right, bottom=pad.top)
    else:
        pad = C.add("static bar", 0.2, right=C.width, bottom=0)
        C.add("static bar", 0.8, left=0, bottom=0)
        C.add("static bar", LIP_SCALE, right=pad.left, bottom=pad.top)
    C.set_goal(ball, pad)
