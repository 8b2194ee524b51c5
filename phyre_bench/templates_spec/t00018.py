"""00018: the green ball touches the blue ball. A gray dynamic jar stands on the floor with the blue
ball inside; above it a long static shelf starts 10–20 % of the width right of the jar's left edge and
runs to the right wall. On the shelf's left end an upside-down gray jar covers the small green ball, and
a long static bar tilted 30–70° leans from the right wall onto the shelf. Choices where the spec is
vague: jar x is the bottom jar's centre, blue ball .05, tilted bar length .5; "hard" combinations
skipped are a shelf end more than a jar width right of the jar, or a tilted bar leaving the scene.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template
from phyre_bench.shapes import jar_dimensions


@template("00018", SearchParams(exclude_trivial=True, diversify=True),
          shelf_y=np.linspace(0.4, 0.65, 10), jar_scale=[0.15, 0.175, 0.2],
          jar_x=np.linspace(0.25, 0.5, 5), bar_angle=[30, 50, 70], shelf_offset=[0.1, 0.15, 0.2])
def build(C, shelf_y, jar_scale, jar_x, bar_angle, shelf_offset):
    jar = C.add("dynamic jar", jar_scale, center_x=jar_x * C.width, bottom=0)
    wall = jar_dimensions(jar_scale)[3]
    blue = C.add("dynamic ball", 0.05, center_x=jar.center_x, bottom=jar.bottom + wall)
    shelf_left = jar.left + shelf_offset * C.width
    if shelf_left > jar.right + jar.width:
        raise Skip("the shelf starts too far right of the bottom jar")
    shelf = C.add("static bar", 1.0, left=shelf_left, top=shelf_y * C.height)
    cover = C.add("dynamic jar", 0.12, angle=180, left=shelf.left, bottom=shelf.top)
    green = C.add("dynamic ball", 0.05, center_x=cover.center_x, bottom=shelf.top)
    ramp = C.add("static bar", 0.5, angle=bar_angle, right=C.width, bottom=shelf.top)
    if ramp.top > C.height:
        raise Skip("the tilted bar leaves the scene")
    C.set_goal(green, blue)

