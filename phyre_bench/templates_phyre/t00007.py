"""00007: the green ball touches the purple floor pad. The ball falls from the top edge into a funnel
of two static bars (tilted 20–30°, their tops at 90 % height); the pad (a fifth of the width) lies
at the bottom on one side, the rest of the floor and a static bar as long as the pad lying on that
floor next to it on the other. Funnels whose gap is no wider than the ball are skipped."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00007", SearchParams(exclude_trivial=True, diversify=True, max_search=400),
          task_set="phyre", ball_scale=np.linspace(0.05, 0.1, 1),
          ball_x=np.linspace(0.4, 0.6, 20), angle=np.linspace(20, 30, 10),
          target_side=["left", "right"])
def build(C, ball_scale, ball_x, angle, target_side):
    ball = C.add("dynamic ball", ball_scale, top=C.height, center_x=ball_x * C.width)
    pad = C.add("static bar", 0.2, bottom=0)
    floor = C.add("static bar", 0.8, bottom=0)
    box = C.add("static bar", 0.2, bottom=floor.top)
    if target_side == "left":
        pad.set(left=0)
        floor.set(left=pad.right)
        box.set(left=pad.right)
    else:
        pad.set(right=C.width)
        floor.set(right=pad.left)
        box.set(right=pad.left)
    left_bar = C.add("static bar", 0.5, angle=-angle, left=0, top=0.9 * C.height)
    right_bar = C.add("static bar", 0.5, angle=angle, right=C.width, top=0.9 * C.height)
    if right_bar.left - left_bar.right <= ball_scale * C.height:
        raise Skip("the funnel's gap is no wider than the ball")
    C.set_goal(ball, pad)
