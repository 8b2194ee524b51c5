"""00015: the green ball touches the purple floor. Two short static bars tilted 5° make a shallow V
whose inner corner is at (x, y); the green ball rests in it, its bottom 0.1 % of the height above
the corner."""
import math

import numpy as np

from phyre_bench.creator import SearchParams, template

TILT = 5  # degrees each bar of the V is tilted
CLEARANCE = 0.001  # of the scene's height, between the ball's bottom and the V's corner


@template("00015", SearchParams(exclude_trivial=True, diversify=True, max_search=500),
          task_set="phyre", x=np.linspace(0.2, 0.8, 10), y=np.linspace(0.2, 0.5, 10),
          bar_size=np.linspace(0.05, 0.1, 5))
def build(C, x, y, bar_size):
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    left_bar = C.add("static bar", bar_size, angle=360 - TILT, right=x * C.width,
                     bottom=y * C.height)
    right_bar = C.add("static bar", bar_size, angle=TILT, left=left_bar.right,
                      bottom=left_bar.bottom)
    drop = (bar_size * math.sin(math.radians(TILT)) - CLEARANCE) * C.height
    ball = C.add("dynamic ball", 0.1, center_x=x * C.width, bottom=right_bar.top - drop)
    C.set_goal(ball, floor)
