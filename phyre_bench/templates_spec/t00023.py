"""00023: the green ball touches the blue ball. On the left a see-saw launcher: a static step (length .3)
at a low height carries a gray pivot ball, a gray bar balanced on it and the small green ball on the
bar's left end; a static ball near the ceiling above the pivot blocks the high route. On the right a
static step (length .3, tilted −10…+10°) at the right wall holds a gray jar with the blue ball inside.
Selection uses PHYRE's 10k-action budget: its solve rates are as low as PHYRE's (~0.001), so the
2,000-action budget accepted only 4 % of the candidates. A candidate still gives up after 2,000 actions
without any solve (instead of 5,000): 9 in 10 candidates never solve, and they would otherwise cost
most of the selection's time. Choices where the spec is
vague: the left step's top is at "base" of the height, the right step's top
.3 + "height difference" above it; the jar stands tilted with the step; blue ball .05, blocker .1.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, Skip, template
from phyre_bench.shapes import jar_dimensions

STEP = 0.3
PIVOT = 0.15
LEVER = 0.4
BALL = 0.05
BLOCKER = 0.1


@template("00023", SearchParams(exclude_trivial=True, diversify=True, max_search=1000,
                               budget=10000, give_up=2000),
          height_diff=np.linspace(-0.3, 0.3, 10), base=[0.01, 0.1], jar_scale=[0.15, 0.225, 0.3],
          jar_right=np.linspace(0.9, 0.98, 3), jar_angle=np.linspace(-10, 10, 13),
          step_x=np.linspace(0.05, 0.2, 5))
def build(C, height_diff, base, jar_scale, jar_right, jar_angle, step_x):
    thick = C.width / 50
    step = C.add("static bar", STEP, left=step_x * C.width, top=base * C.height)
    pivot = C.add("dynamic ball", PIVOT, center_x=step.center_x, bottom=step.top)
    lever = C.add("dynamic bar", LEVER, center_x=pivot.center_x, bottom=pivot.top)
    green = C.add("dynamic ball", BALL, left=lever.left, bottom=lever.top)
    C.add("static ball", BLOCKER, center_x=pivot.center_x, top=C.height - 5)

    right_top = (base + 0.3 + height_diff) * C.height
    if right_top < 0.05 * C.height:
        raise Skip("the right step would be at the floor")
    shelf = C.add("static bar", STEP, angle=jar_angle, right=C.width, top=right_top)
    # Put the jar upright on the shelf's top surface (tilted with it), right edge at jar_right.
    a = math.radians(jar_angle)
    d = np.array([math.cos(a), math.sin(a)])
    n = np.array([-math.sin(a), math.cos(a)])
    wall = jar_dimensions(jar_scale)[3]
    centre = np.array([shelf.x, shelf.y])
    jar = C.add("dynamic jar", jar_scale, angle=jar_angle)
    jar.x, jar.y = (centre + (thick / 2 + wall / 2) * n).tolist()
    shift = (jar_right * C.width - jar.right) / math.cos(a)
    jar.x, jar.y = (np.array([jar.x, jar.y]) + shift * d).tolist()
    if abs(shift) + jar_dimensions(jar_scale)[2] / 2 > STEP * C.width / 2:
        raise Skip("the jar does not stand on the right step")
    radius = int(BALL * C.width / 2) + 0.5
    blue = C.add("dynamic ball", BALL)
    blue.x, blue.y = (np.array([jar.x, jar.y]) + (wall / 2 + radius + 0.2) * n).tolist()
    C.set_goal(green, blue)
