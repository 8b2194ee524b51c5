"""00020: the green ball touches the purple bar. Left of a vertical divider (x .5–.6 of the width) is a
column of 10 parallel static bars sloping down toward it; the green ball starts at 90 % height in the
channel between them and the divider. The divider is two bars leaving a hole twice the ball's diameter
level with the lower end of one of the sloping bars; a gray ball sits right of the divider and the purple
floor covers only the right side. Deviations: 10 bars 15 % of the height apart do not fit in the scene,
so their lower ends are spaced 8.5 % apart from 4 % of the height up; the "wall gap" is the channel's
clearance beyond the ball's diameter; the gray ball (scale .08) is at 30 % height when the hole is in
the upper half of the scene, else at 90 %. Selection: PHYRE keeps 00020's first 100 candidates with no
flags at all; in our engine most of them are never solved by 10k random actions, so we keep the first 100
with 3 solves (stable or not) within PHYRE's 10k-action budget.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

BALL = 0.08
BAR_LENGTH = 0.3


@template("00020", SearchParams(require_stable=False, budget=10000),
          hole_index=list(range(10)), divider_x=np.linspace(0.5, 0.6, 4),
          angle=np.linspace(10, 45, 5), wall_gap=[0.01, 0.05])
def build(C, hole_index, divider_x, angle, wall_gap):
    green_d = 2 * (int(BALL * C.width / 2) + 0.5)
    divider_center = divider_x * C.width
    divider_half = C.width / 50 / 2
    channel_right = divider_center - divider_half
    channel_left = channel_right - green_d - wall_gap * C.width
    bars = [C.add("static bar", BAR_LENGTH, angle=-angle, right=channel_left,
                  bottom=(0.04 + 0.085 * i) * C.height) for i in range(10)]
    if min(b.left for b in bars) < 0:
        raise Skip("the sloping bars do not fit")
    hole_bottom = bars[hole_index].bottom
    hole_top = hole_bottom + 2 * green_d
    if hole_top > C.height - 2:
        raise Skip("no room for the upper divider part")
    C.add("static bar", hole_bottom / C.width, angle=90, center_x=divider_center, bottom=0)
    C.add("static bar", (C.height - hole_top) / C.width, angle=90, center_x=divider_center,
          bottom=hole_top)
    green = C.add("dynamic ball", BALL, center_x=(channel_left + channel_right) / 2,
                  center_y=0.9 * C.height)
    gray_y = 0.3 if hole_bottom + green_d > C.height / 2 else 0.9
    C.add("dynamic ball", BALL, left=divider_center + divider_half + 1, center_y=gray_y * C.height)
    floor = C.add("static bar", (C.width - divider_center - divider_half) / C.width,
                  right=C.width, bottom=0)
    C.set_goal(green, floor)
