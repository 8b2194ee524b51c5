"""00021: the green ball touches the purple jar. A chain from left to right: a static down-ramp from the
left wall, a gray see-saw plank on two small static balls (a stop under its lowered left end and a
fulcrum) above a static base, a second down-ramp, a static purple jar (scale = plank length), a third
down-ramp and a static landing bar; the small green ball starts at the top of the first ramp under a
static ceiling 10 % of the height above it and settles in the dip at the see-saw's lowered end. Choices
where the spec is vague: h0 is the first ramp's top, all ramps have length w1, the fulcrum is 65 % along
the plank, the plank's tilt is just enough to stop the ball, and the jar rim is 3 px below ramp 2's end.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

BALL = 0.05
PEG = 0.04
FULCRUM = 0.65  # fulcrum position along the plank, from its left end
# The fulcrum's top lies HUMP x (the ball's drop into the dip) above the dip: the ball loses enough
# energy at the kink that it cannot roll over unaided (calibrated on our engine: 0.5 lets it through).
HUMP = 0.55
MAX_TILT = 25.0  # degrees; steeper and the plank slides off its supports


# Its instances are rarely solvable (PHYRE's median rate 0.0011), so it gets PHYRE's 10,000-action
# budget instead of our usual 2,000, and grids for h0 and angle twice / 5/3 as fine as PHYRE's (15 and
# 3 values): PHYRE's grid leaves only ~200 buildable candidates here, too few to select 100 from.
@template("00021", SearchParams(exclude_trivial=True, diversify=True, max_search=300, budget=10000),
          h0=np.linspace(0.2, 0.5, 30), w1=np.linspace(0.1, 0.2, 3), w2=np.linspace(0.15, 0.3, 3),
          angle=np.linspace(10, 20, 5))
def build(C, h0, w1, w2, angle):
    thick = C.width / 50
    a = math.radians(angle)
    radius = int(BALL * C.width / 2) + 0.5
    peg_r = int(PEG * C.width / 2) + 0.5

    ramp1 = C.add("static bar", w1, angle=-angle, left=0, top=h0 * C.height)
    # The green ball starts on ramp1's top surface, touching the left wall.
    cx = radius + 0.5
    surface = ramp1.top + thick * math.sin(a) * math.tan(a) - (cx - ramp1.left) * math.tan(a)
    start_y = surface + radius / math.cos(a) + 0.3
    dip = ramp1.bottom + thick * math.cos(a) - 1  # plank top at its lowered left end
    drop = start_y - (dip + radius)  # what the ball falls from its start into the dip

    length = w2 * C.width
    sin_b = HUMP * drop / (FULCRUM * length)
    if sin_b > math.sin(math.radians(MAX_TILT)):
        raise Skip("the see-saw would have to be too steep")
    b = math.asin(sin_b)
    d = np.array([math.cos(b), math.sin(b)])
    n = np.array([-math.sin(b), math.cos(b)])
    # Centre-line point of the plank's left end, so that its top-left corner is at (ramp1.right, dip).
    left_end = np.array([ramp1.right + 0.5 + thick / 2 * math.sin(b), dip - thick / 2 * math.cos(b)])
    plank = C.add("dynamic bar", w2, angle=math.degrees(b))
    plank.x, plank.y = (left_end + length / 2 * d).tolist()
    contact = left_end + FULCRUM * length * d
    stop = C.add("static ball", PEG)
    stop.x, stop.y = (left_end + 6 * d - (thick / 2 + peg_r) * n).tolist()
    fulcrum = C.add("static ball", PEG)
    fulcrum.x, fulcrum.y = (contact - (thick / 2 + peg_r) * n).tolist()
    base_length = FULCRUM * length - 6 + 4 * peg_r
    base = C.add("static bar", base_length / C.width, angle=math.degrees(b))
    base_mid = (np.array([stop.x, stop.y]) + np.array([fulcrum.x, fulcrum.y])) / 2
    base.x, base.y = (base_mid - (peg_r + thick / 2) * n).tolist()

    # Where the plank's right end comes down when the see-saw tips the other way.
    right_end = contact + (1 - FULCRUM) * length * np.array([math.cos(b), -math.sin(b)])
    underside = right_end[1] - thick / 2 * math.cos(b)
    ramp2 = C.add("static bar", w1, angle=-angle, left=right_end[0] - 6,
                  top=underside + 6 * math.tan(b) - 0.5)
    jar = C.add("static jar", w2, left=ramp2.right + 1,
                top=ramp2.bottom + thick * math.cos(a) - 3)
    if jar.bottom < 0:
        raise Skip("no room for the jar")
    ramp3 = C.add("static bar", w1, angle=-angle, left=jar.right + 0.5, top=jar.top)
    if ramp3.right > C.width - 5:
        raise Skip("the chain does not fit in the scene")
    C.add("static bar", (C.width - ramp3.right) / C.width, right=C.width, top=ramp3.bottom)
    ball = C.add("dynamic ball", BALL, center_x=cx, center_y=start_y)
    C.add("static bar", 1.0, left=0, bottom=ball.top + 0.1 * C.height)
    C.set_goal(ball, jar)
