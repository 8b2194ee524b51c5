"""00017: the green ball touches the purple bar (the floor). A gray dynamic bar stands upright on the
purple floor with a big green ball balanced on its top; a static full-width ceiling sits 1 % of the
height above the ball, and small static 45° ramps fill both bottom corners (resting on the floor).
"""
import numpy as np

from phyre_bench.creator import SearchParams, template


@template("00017", SearchParams(exclude_trivial=True, diversify=True),
          bar_height=np.linspace(0.2, 0.5, 5), bar_x=np.linspace(0.2, 0.8, 5),
          ball_scale=np.linspace(0.05, 0.25, 5), ramp_length=np.linspace(0.05, 0.2, 5))
def build(C, bar_height, bar_x, ball_scale, ramp_length):
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    bar = C.add("dynamic bar", bar_height, angle=90, center_x=bar_x * C.width, bottom=floor.top)
    ball = C.add("dynamic ball", ball_scale, center_x=bar.center_x, bottom=bar.top)
    C.add("static bar", 1.0, left=0, bottom=ball.top + 0.01 * C.height)
    C.add("static bar", ramp_length, angle=-45, left=0, bottom=floor.top)
    C.add("static bar", ramp_length, angle=45, right=C.width, bottom=floor.top)
    C.set_goal(ball, floor)
