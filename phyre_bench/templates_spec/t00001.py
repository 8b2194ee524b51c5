"""00001: make the green ball touch the purple bar. A long static shelf lies just above the floor (top at
20 px, centred, length .99 - 2 x ball scale) with a 65-degree static leg at each end; a full-height purple
wall bar stands at the left or right edge and the green ball floats 0-40 px above the shelf.
The spec does not say how the 65-degree end bars sit: here they are legs slanting outward from the shelf
ends down to the floor, so the slot between shelf end and wall (narrower than the ball) stays open.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

SHELF_TOP = 20.0
LEG_ANGLE = 65.0


@template("00001", SearchParams(),
          ball_x=np.linspace(0.1, 0.9, 32), ball_y=np.linspace(0, 40, 8),
          ball_scale=np.linspace(0.05, 0.12, 5), side=["left", "right"])
def build(C, ball_x, ball_y, ball_scale, side):
    if (side == "left" and ball_x > 0.7) or (side == "right" and ball_x < 0.3):
        raise Skip("the ball is too far from the purple wall")
    shelf = C.add("static bar", 0.99 - 2 * ball_scale, center_x=C.width / 2, top=SHELF_TOP)
    # Legs: from each shelf end down to the floor, slanting outward at 65 degrees.
    leg_scale = (shelf.bottom / np.sin(np.radians(LEG_ANGLE))) / C.width
    C.add("static bar", leg_scale, angle=LEG_ANGLE, right=shelf.left + 1, bottom=0)
    C.add("static bar", leg_scale, angle=-LEG_ANGLE, left=shelf.right - 1, bottom=0)
    if side == "left":
        wall = C.add("static bar", 1.0, angle=90, left=0, bottom=0)
    else:
        wall = C.add("static bar", 1.0, angle=90, right=C.width, bottom=0)
    ball = C.add("dynamic ball", ball_scale, center_x=ball_x * C.width, bottom=shelf.top + ball_y)
    if ball.left < shelf.left or ball.right > shelf.right:
        raise Skip("the ball is not over the shelf")
    C.set_goal(ball, wall)
