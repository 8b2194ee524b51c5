"""00020: the green ball touches the purple floor. A vertical static divider at vbar_x has a hole
two ball widths tall; left of it ten static bars tilted down to the left (their bottoms 0.15 of the
height apart, three of them above the scene) end 2 px + distance_to_wall left of the green ball,
which hangs at 90 % height 1 px right of their ends. The hole's top is distance_to_wall below the
bottom of bar number bar_y (counted from the first above the floor); candidates whose hole's top
is not between 0.2 and 0.9 of the height are skipped. A gray ball hangs right of the divider, high
when the hole is low, and the purple floor starts 4 px right of the divider.

PHYRE's script declares no search settings: its tasks are the first 100 candidates, solvable or
not (``SearchParams.required`` false)."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

BARS = 10


@template("00020", SearchParams(required=False), task_set="phyre", bar_y=range(10),
          vbar_x_scale=np.linspace(0.5, 0.6, 4), angle=np.linspace(10, 45, 5),
          distance_to_wall=np.linspace(0.01, 0.05, 2))
def build(C, bar_y, vbar_x_scale, angle, distance_to_wall):
    divider_x = vbar_x_scale * C.width
    green = C.add("dynamic ball", 0.08, right=divider_x - 1, bottom=0.9 * C.height)
    above_floor = []  # the bars whose bottom is above the floor: the ones bar_y counts
    for i in range(BARS):
        bar = C.add("static bar", 0.3, angle=-angle, bottom=i * 0.15 * C.height,
                    right=green.left - 2 - distance_to_wall * C.height)
        if bar.bottom > 0:
            above_floor.append(bar)
    green.set(left=above_floor[0].right + 1)
    if bar_y >= len(above_floor):
        raise Skip("no such bar")
    hole_top = above_floor[bar_y].bottom / C.height - distance_to_wall
    if not 0.2 < hole_top < 0.9:
        raise Skip("the hole is too low or too high")
    hole = green.width / C.width * 2
    C.add("static bar", 1.0 - hole_top, angle=90, left=divider_x, top=C.height)
    C.add("static bar", hole_top - hole, angle=90, left=divider_x, bottom=0)
    C.add("dynamic ball", 0.1, left=divider_x + 8,
          bottom=(0.9 if hole_top < 0.7 else 0.3) * C.height)
    floor = C.add("static bar", 1.0, bottom=0, left=divider_x + 4)
    C.set_goal(green, floor)
