"""00015: the green ball touches the purple bar (the floor). Two short static bars (length .05–.1)
tilted -5° and +5° meet at (x, y) and form a shallow V cradle; the green ball (scale .1) rests in
it above the purple floor. Knock the ball out of the cradle. (x, y) is the point where the bars'
bottoms meet; the ball is placed just touching both bars.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, template
from phyre_bench.shapes import BAR_THICKNESS

TILT = 5.0  # degrees


@template("00015", SearchParams(exclude_trivial=True, diversify=True, max_search=500),
          x=np.linspace(0.2, 0.8, 10), y=np.linspace(0.2, 0.5, 10),
          bar_length=np.linspace(0.05, 0.1, 5))
def build(C, x, y, bar_length):
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    C.add("static bar", bar_length, angle=-TILT, right=x * C.width, bottom=y * C.height)
    C.add("static bar", bar_length, angle=TILT, left=x * C.width, bottom=y * C.height)
    ball = C.add("dynamic ball", 0.1, center_x=x * C.width)
    # The bars' inner top corners meet at height y + t*cos(tilt); a ball centred above them touches
    # both upper faces when its centre is r / cos(tilt) above that corner.
    corner = y * C.height + BAR_THICKNESS * math.cos(math.radians(TILT))
    radius = ball.width / 2
    ball.set(center_y=corner + radius / math.cos(math.radians(TILT)) + 0.01)
    C.set_goal(ball, floor)
