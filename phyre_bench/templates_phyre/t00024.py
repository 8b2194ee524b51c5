"""00024: the green ball touches the purple floor. A full-width static shelf at bar_height (its
bottom) has a hole a tenth of the width wide at hole_left; the green ball hangs at the middle, its
bottom at 80 % height, and a slightly bigger gray ball hangs over the hole (its left edge 0.025 of
the width right of the hole's left end, or its right edge as far left of the hole's right end),
ball_distance above the shelf's bottom. Skipped: green balls wholly over the hole, and gray balls
reaching up to the green one."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

BALL_SCALE = 0.1
HOLE = 0.1  # of the width


@template("00024", SearchParams(diversify=True, max_search=800), task_set="phyre",
          hole_left=np.linspace(0.2, 0.8, 12), bar_height=np.linspace(0.15, 0.6, 10),
          ball_distance=np.linspace(0.1, 0.3, 4), confounder=[True, False])
def build(C, hole_left, bar_height, ball_distance, confounder):
    hole_right = hole_left + HOLE
    if hole_right >= 1.0:
        raise Skip("the hole reaches the right wall")
    green = C.add("dynamic ball", BALL_SCALE, center_x=0.5 * C.width, bottom=0.8 * C.height)
    guard_bottom = (bar_height + ball_distance) * C.height
    if confounder:
        guard = C.add("dynamic ball", BALL_SCALE + 0.01, left=(hole_left + 0.025) * C.width,
                      bottom=guard_bottom)
    else:
        guard = C.add("dynamic ball", BALL_SCALE + 0.01, right=(hole_right - 0.025) * C.width,
                      bottom=guard_bottom)
    left_shelf = C.add("static bar", hole_left, left=0, bottom=bar_height * C.height)
    right_shelf = C.add("static bar", 1.0 - hole_right, right=C.width, bottom=bar_height * C.height)
    if green.left >= left_shelf.right and green.right <= right_shelf.left:
        raise Skip("the green ball is wholly over the hole")
    if guard.top >= green.bottom:
        raise Skip("the gray ball reaches up to the green one")
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    C.set_goal(green, floor)
