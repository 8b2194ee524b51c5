"""00000: the green ball touches the blue ball. Two balls hang in mid-air at the same height."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00000", SearchParams(),
          ball1_x=np.linspace(0.05, 0.95, 19), ball2_x=np.linspace(0.05, 0.95, 19),
          ball1_r=[0.06, 0.09, 0.12], ball2_r=[0.06, 0.09, 0.12], height=np.linspace(0.2, 0.8, 5))
def build(C, ball1_x, ball2_x, ball1_r, ball2_r, height):
    if ball2_x <= ball1_x:
        raise Skip("the blue ball must be right of the green one")
    if (ball2_x - ball1_x) * C.width < max(ball1_r, ball2_r) * C.width:
        raise Skip("balls too close")
    green = C.add("dynamic ball", ball1_r, center_x=ball1_x * C.width, bottom=height * C.height)
    blue = C.add("dynamic ball", ball2_r, center_x=ball2_x * C.width, bottom=height * C.height)
    C.set_goal(green, blue)
