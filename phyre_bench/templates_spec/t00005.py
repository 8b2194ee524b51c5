"""00005: make the green ball touch the purple bar (the floor). A gray jar (scale .15-.40) stands upright
on a full-width purple floor or floats 10-20 % of the height above it at the start, and the green ball
(scale .1) hangs at 70-90 % of the height right above the jar's centre: keep the ball out of the jar so
that it reaches the floor.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00005", SearchParams(diversify=True),
          jar_x=np.linspace(0.2, 0.7, 6), jar_y=[0.0, 0.1, 0.2],
          jar_scale=np.linspace(0.15, 0.40, 6), ball_y=[0.7, 0.8, 0.9])
def build(C, jar_x, jar_y, jar_scale, ball_y):
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    jar = C.add("dynamic jar", jar_scale, center_x=jar_x * C.width,
                bottom=floor.top + jar_y * C.height)
    ball = C.add("dynamic ball", 0.1, center_x=jar.center_x, center_y=ball_y * C.height)
    if ball.bottom <= jar.top:
        raise Skip("the ball starts inside the jar")
    C.set_goal(ball, floor)
