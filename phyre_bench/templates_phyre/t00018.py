"""00018: the green ball touches the blue ball. A jar stands on the floor with the blue ball in it
(its bottom 10 px above the floor, its scale growing with the jar's). Above it a full-width static
shelf (its bottom at bar_y) starts bar_offset right of the jar's left edge; on the shelf's left end
an upturned small jar covers the green ball. A full-length static bar slants up from the shelf's
bottom height, its left edge at 0.7 of the width or 10 px right of the cover, whichever is further
right. Skipped: high shelves over jars right of 0.4 of the width (PHYRE's "hard tasks"), and
shelves starting within 3 ball widths of the left edge."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00018", SearchParams(exclude_trivial=True, diversify=True), task_set="phyre",
          bar_y=np.linspace(0.4, 0.65, 10), bottom_jar_scale=np.linspace(0.15, 0.20, 3),
          bottom_jar_x=np.linspace(0.25, 0.50, 5), right_diag_angle=np.linspace(30, 70, 3),
          bar_offset=np.linspace(0.1, 0.2, 3))
def build(C, bar_y, bottom_jar_scale, bottom_jar_x, right_diag_angle, bar_offset):
    if bar_y >= 0.6 and bottom_jar_x > 0.4:
        raise Skip("a hard task: a high shelf over a jar far to the right")
    jar = C.add("dynamic jar", bottom_jar_scale, center_x=bottom_jar_x * C.width, bottom=0)
    blue = C.add("dynamic ball", 0.05 + bottom_jar_scale / 8, center_x=jar.center_x, bottom=10)
    shelf = C.add("static bar", 1.0, left=jar.left + bar_offset * C.width,
                  bottom=bar_y * C.height)
    cover = C.add("dynamic jar", 0.12, angle=180, left=shelf.left, bottom=shelf.top)
    green = C.add("dynamic ball", 0.05, center_x=cover.left + cover.width / 2, bottom=shelf.top)
    if shelf.left < 3 * green.width:
        raise Skip("the shelf starts too near the left edge")
    C.add("static bar", 1.0, angle=right_diag_angle, bottom=shelf.bottom,
          left=max(0.7 * C.width, cover.right + 10))
    C.set_goal(green, blue)
