"""00004: make the green ball touch the blue bar. A beam balance: a full-width static shelf at .1-.6 of the
height carries a static ball fulcrum (scale .1) with a blue beam (length .3-.45) balanced on top; the green
ball (scale .1) drops from 90 % height onto the beam, and two short vertical static guard bars stand on the
shelf just outside the beam ends. The ball has to stay on the beam instead of tipping it and rolling off.
The spec gives no guard size: here they are 4 px tall, 3 px beyond the beam ends (taller guards trap the
ball against the tipped beam, which makes most tasks trivial).
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

GUARD_LENGTH = 4.0  # px
GUARD_GAP = 3.0  # px between a beam end and its guard


@template("00004", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          shelf_y=np.linspace(0.1, 0.6, 12), ball_x=np.linspace(0.2, 0.8, 14),
          fulcrum_x=np.linspace(0.25, 0.65, 5), beam_length=np.linspace(0.3, 0.45, 8))
def build(C, shelf_y, ball_x, fulcrum_x, beam_length):
    shelf = C.add("static bar", 1.0, left=0, bottom=shelf_y * C.height)
    fulcrum = C.add("static ball", 0.1, center_x=fulcrum_x * C.width, bottom=shelf.top)
    beam = C.add("dynamic bar", beam_length, center_x=fulcrum.center_x, bottom=fulcrum.top)
    ball = C.add("dynamic ball", 0.1, center_x=ball_x * C.width, center_y=0.9 * C.height)
    if not beam.left < ball.center_x < beam.right:
        raise Skip("the ball does not drop onto the beam")
    guard_scale = GUARD_LENGTH / C.width
    C.add("static bar", guard_scale, angle=90, right=beam.left - GUARD_GAP, bottom=shelf.top)
    C.add("static bar", guard_scale, angle=90, left=beam.right + GUARD_GAP, bottom=shelf.top)
    C.set_goal(ball, beam)
