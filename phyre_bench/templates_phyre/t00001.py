"""00001: the green ball touches the purple wall. A static shelf (its top 20 px above the floor,
nearly as wide as the scene) rests on two static legs slanting outward at 65°; the purple wall
stands at the left or the right edge, and the ball sits over the shelf, its left edge at ball_x,
up to 40 px above the shelf. Skipped: balls whose centre is not over the shelf, or more than 70 %
of the width from the wall.

PHYRE's script declares no search settings: its tasks are the first 100 candidates, solvable or
not (``SearchParams.required`` false)."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

SHELF_TOP = 20  # px
LEG_ANGLE = 65  # degrees from the horizontal
LEG_OVERLAP = 5  # px each leg's top reaches in under the shelf


@template("00001", SearchParams(required=False), task_set="phyre",
          ball_x=np.linspace(0.1, 0.9, 32), ball_y=np.linspace(0, 40, 8),
          ball_r=np.linspace(0.05, 0.12, 5), left=[True, False])
def build(C, ball_x, ball_y, ball_r, left):
    wall = C.add("static bar", 1.0, left=0, angle=90, bottom=0)
    if not left:
        wall.set(right=C.width)
    shelf = C.add("static bar", 0.99 - 2 * ball_r, center_x=C.width / 2, top=SHELF_TOP)
    C.add("static bar", 0.2, angle=LEG_ANGLE, right=shelf.left + LEG_OVERLAP, top=shelf.top)
    C.add("static bar", 0.2, angle=-LEG_ANGLE, left=shelf.right - LEG_OVERLAP, top=shelf.top)
    ball = C.add("dynamic ball", ball_r, left=ball_x * C.width, bottom=ball_y + shelf.top)
    if not shelf.left < ball.center_x < shelf.right:
        raise Skip("the ball's centre is not over the shelf")
    if abs(ball.center_x - wall.center_x) > 0.7 * C.width:
        raise Skip("the ball is too far from the purple wall")
    C.set_goal(ball, wall)
