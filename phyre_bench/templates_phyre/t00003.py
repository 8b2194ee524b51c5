"""00003: the green bar touches the purple wall. A small jar stands on the floor with a green bar
upright in it (its bottom 4 px above the floor, up to 2 px off the jar's axis). The wall is the
left one when the bar, toppled, would reach it (bar length + 40 px beyond its left edge), else
the right one on the same rule; jars within one bar thickness of a side are skipped."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

REACH = 40  # px a toppled bar may fall short of the wall and still count as able to reach it


@template("00003", SearchParams(), task_set="phyre",
          jar_x=np.linspace(0.05, 0.95, 20), bar_scale=np.linspace(0.2, 0.5, 4),
          jitter_x=np.linspace(-2, 2, 5))
def build(C, jar_x, bar_scale, jitter_x):
    jar = C.add("dynamic jar", 0.1, angle=0, center_x=jar_x * C.width, bottom=0)
    bar = C.add("dynamic bar", bar_scale, angle=90, center_x=jar.center_x + jitter_x, bottom=4)
    if jar.left <= bar.width or jar.right >= C.width - 1 - bar.width:
        raise Skip("the jar is too near a side")
    if bar.height + REACH > bar.left:
        wall = C.add("static bar", 1.0, angle=90, left=0, bottom=0)
    elif bar.height + REACH > C.width - bar.right:
        wall = C.add("static bar", 1.0, angle=90, right=C.width, bottom=0)
    else:
        raise Skip("the bar cannot reach either wall")
    C.set_goal(bar, wall)
