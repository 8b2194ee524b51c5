"""00003: make the green bar touch the purple bar. A small gray jar (scale .1) stands upright on the floor
as a vase with a green bar (length .2-.5) standing vertically in it; a full-height purple bar stands at
the left or right edge, on whichever side is nearer, and only if the bar can reach it (distance from the
bar to the wall under the bar's length + 40 px). Knock the bar over onto the wall.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

REACH_MARGIN = 40.0  # px


@template("00003", SearchParams(),
          jar_x=np.linspace(0.05, 0.95, 20), bar_scale=np.linspace(0.2, 0.5, 4),
          jitter=np.linspace(-2, 2, 5))
def build(C, jar_x, bar_scale, jitter):
    jar = C.add("dynamic jar", 0.1, center_x=jar_x * C.width, bottom=0)
    base_thickness = jar.geometry.parts[0].vertices[2][1] * 2  # the base slab is centred on the origin
    bar = C.add("dynamic bar", bar_scale, angle=90, center_x=jar.center_x + jitter,
                bottom=jar.bottom + base_thickness)
    if bar.center_x < C.width / 2:
        wall = C.add("static bar", 1.0, angle=90, left=0, bottom=0)
        distance = bar.left - wall.right
    else:
        wall = C.add("static bar", 1.0, angle=90, right=C.width, bottom=0)
        distance = wall.left - bar.right
    if distance >= bar_scale * C.width + REACH_MARGIN:
        raise Skip("the bar cannot reach the wall")
    C.set_goal(bar, wall)
