"""00002: make the green ball touch the purple bar (the floor). A static horizontal obstacle bar (length
.1-.7, bottom at .3-.7 of the height, left end at 0-1 of the width) hangs in mid-air with the green ball at
90 % height right above its centre, over a full-width purple floor: the ball lands on the obstacle and
must be pushed off it.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00002", SearchParams(exclude_trivial=True, diversify=True),
          width=np.linspace(0.1, 0.7, 7), x=np.linspace(0, 1, 11), y=np.linspace(0.3, 0.7, 5))
def build(C, width, x, y):
    if x + width > 1 + 1e-9:
        raise Skip("the obstacle sticks out on the right")
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    obstacle = C.add("static bar", width, left=x * C.width, bottom=y * C.height)
    ball = C.add("dynamic ball", 0.1, center_x=obstacle.center_x, center_y=0.9 * C.height)
    C.set_goal(ball, floor)
