"""00024: the green ball touches the purple bar (the floor). The green ball hangs at x = .5, 80 % of the
height, not over the hole of the two-piece static shelf below it (10 % wide hole); a slightly larger gray
guard ball hangs at the hole's left or right edge 10–30 % of the height above the shelf, and the
purple floor is below. The ball has to get through the hole. Choices where the spec is vague: the
shelf height is its top; the guard hangs just beside the chosen hole edge, over the shelf, so it lands
next to the hole and guards that side (hung over the hole it would plug it for good in our engine).
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

HOLE = 0.1
GUARD = 0.11


@template("00024", SearchParams(diversify=True, max_search=800),
          hole_left=np.linspace(0.2, 0.8, 12), shelf_y=np.linspace(0.15, 0.6, 10),
          guard_y=np.linspace(0.1, 0.3, 4), guard_left=[True, False])
def build(C, hole_left, shelf_y, guard_y, guard_left):
    left_edge, right_edge = hole_left * C.width, (hole_left + HOLE) * C.width
    green = C.add("dynamic ball", 0.1, center_x=0.5 * C.width, center_y=0.8 * C.height)
    if green.right > left_edge and green.left < right_edge:
        raise Skip("the green ball is over the hole")
    shelf_l = C.add("static bar", hole_left, left=0, top=shelf_y * C.height)
    C.add("static bar", 1 - hole_left - HOLE, left=right_edge, top=shelf_l.top)
    guard = C.add("dynamic ball", GUARD, bottom=shelf_l.top + guard_y * C.height)
    if guard_left:
        guard.set(right=left_edge - 0.5)
    else:
        guard.set(left=right_edge + 0.5)
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    C.set_goal(green, floor)
