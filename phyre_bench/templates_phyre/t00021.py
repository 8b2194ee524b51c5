"""00021: the green ball touches the purple static jar (a chain). From the left edge the ball, its
bottom at the top of the first ramp's box, rolls down a chain, each piece 0.5 % of the width after
the last: a ramp (tilted `angle`, spanning w1 of the width, its bottom at h0), a level dynamic
see-saw (w2 long) on two static balls (under its middle and its right end) with a static bar of its
length under them, a second ramp whose top is level with the see-saw's, the purple jar (scale w2)
hanging from the second ramp's bottom height, a third ramp whose top is level with the jar's, and a
level landing bar filling the rest of the width. A static ceiling's top is 0.1 of the height above
the ball. Skipped: landing bars shorter than 0.2, ceilings above the scene, and landing bars or jars
below the floor."""
import math

import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

GAP = 0.005  # of the width, between consecutive pieces of the chain


# PHYRE's 10,000-action budget, as in the shipped 00021: its grid builds only 126 candidates, and at
# 2,000 actions only 22 of them passed (PHYRE's median solve rate here is 0.0011).
@template("00021", SearchParams(exclude_trivial=True, diversify=True, max_search=300, budget=10000),
          task_set="phyre", h0=np.linspace(0.2, 0.5, 15), w1=np.linspace(0.1, 0.2, 3),
          w2=np.linspace(0.15, 0.3, 3), angle=np.linspace(10, 20, 3))
def build(C, h0, w1, w2, angle):
    gap = GAP * C.width
    ramp_scale = w1 / math.cos(math.radians(angle))  # spans w1 of the width
    ramp1 = C.add("static bar", ramp_scale, angle=360 - angle, left=0, bottom=h0 * C.height)
    seesaw = C.add("dynamic bar", w2, left=ramp1.right + gap, bottom=ramp1.bottom)
    middle = C.add("static ball", 0.05, center_x=seesaw.center_x, top=seesaw.bottom)
    C.add("static ball", 0.05, right=seesaw.right, top=seesaw.bottom)
    C.add("static bar", w2, left=seesaw.left, top=middle.bottom)
    ramp2 = C.add("static bar", ramp_scale, angle=360 - angle, left=seesaw.right + gap,
                  top=seesaw.top)
    jar = C.add("static jar", w2, left=ramp2.right + gap, top=ramp2.bottom)
    ramp3 = C.add("static bar", ramp_scale, angle=360 - angle, left=jar.right + gap, top=jar.top)
    landing_scale = 1.0 - 3 * w1 - 2 * w2 - 5 * gap / C.width
    if landing_scale < 0.2:
        raise Skip("no room for the landing bar")
    landing = C.add("static bar", landing_scale, left=ramp3.right + gap, bottom=ramp3.bottom)
    ball = C.add("dynamic ball", 0.05, left=0, bottom=ramp1.top)
    ceiling = C.add("static bar", 1.0, left=0, top=ball.top + 0.1 * C.height)
    if ceiling.top > C.height or landing.bottom < 0 or jar.bottom < 0:
        raise Skip("the chain does not fit in the scene")
    C.set_goal(ball, jar)
