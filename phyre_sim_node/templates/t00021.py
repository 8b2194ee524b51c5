"""00021: the green ball touches the purple jar. A chain from left to right: a static down-ramp from the
left wall, a gray see-saw plank resting on two small static balls above a static base, a second
down-ramp, a gap, a static purple jar (scale = plank length) hanging in the air with its rim level with
the second ramp's end, a third down-ramp from the jar's right rim and a static landing bar to the right
wall. The small green ball starts at the top of the first ramp under a static ceiling 10 % of the
height above it; unaided it rolls down the chain and drops into the gap. Choices where the spec is
vague: h0 is the first ramp's top, all ramps have length w1 and the given angle, the gap is two ball
diameters, the jar floats 15 px above the floor (so a ball on the floor passes under it), and
combinations that do not fit in the scene are skipped.
"""
import math

import numpy as np

from ..creator import Skip, SearchParams, template
from ..shapes import jar_dimensions

BALL = 0.05
PEG = 0.04


@template("00021", SearchParams(exclude_trivial=True, diversify=True, max_search=300),
          h0=np.linspace(0.2, 0.5, 15), w1=np.linspace(0.1, 0.2, 3), w2=np.linspace(0.15, 0.3, 3),
          angle=np.linspace(10, 20, 3))
def build(C, h0, w1, w2, angle):
    thick = C.width / 50
    a = math.radians(angle)

    def end_surface(ramp):
        """Height of a down-ramp's top surface at its lower (right) end."""
        return ramp.bottom + thick * math.cos(a)

    ramp1 = C.add("static bar", w1, angle=-angle, left=0, top=h0 * C.height)
    plank = C.add("dynamic bar", w2, left=ramp1.right + 0.5, top=end_surface(ramp1) - 1)
    pegs = [C.add("static ball", PEG, center_x=plank.left + f * plank.width, top=plank.bottom)
            for f in (0.25, 0.75)]
    C.add("static bar", w2, center_x=plank.center_x, top=pegs[0].bottom)
    ramp2 = C.add("static bar", w1, angle=-angle, left=plank.right + 0.5, top=plank.top - 1)
    radius = int(BALL * C.width / 2) + 0.5
    jar = C.add("static jar", w2, left=ramp2.right + 4 * radius, top=end_surface(ramp2))
    if jar.bottom < 0:
        raise Skip("no room for the jar")
    if jar.right > C.width - 10:
        raise Skip("the chain does not fit in the scene")
    C.add("static bar", w1, angle=-angle, left=jar.right + 0.5, top=jar.top)
    # The landing bar slopes down to the left from the jar's foot, under the gap, so a ball that
    # falls short of the jar rolls away instead of resting against it.
    base_left = jar.center_x - jar_dimensions(w2)[2] / 2
    C.add("static bar", 0.3, angle=15, right=base_left, top=jar.bottom + 6)
    # The green ball rests on ramp1's top surface, touching the left wall.
    cx = radius + 0.5
    surface = ramp1.top + thick * math.sin(a) * math.tan(a) - (cx - ramp1.left) * math.tan(a)
    ball = C.add("dynamic ball", BALL, center_x=cx, center_y=surface + radius / math.cos(a) + 0.3)
    C.add("static bar", 1.0, left=0, bottom=ball.top + 0.1 * C.height)
    C.set_goal(ball, jar)
