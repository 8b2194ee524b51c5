"""00000: the green ball touches the blue ball. Two balls hang in mid-air at the same height. PHYRE
skips pairs whose gap between the balls' facing edges is below the larger scale × the scene's width,
and pairs with the green ball touching the left edge or the blue one within 1 px of the right."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00000", SearchParams(), task_set="phyre",
          ball1_x=np.linspace(0.05, 0.95, 19), ball2_x=np.linspace(0.05, 0.95, 19),
          ball1_r=np.linspace(0.06, 0.12, 3), ball2_r=np.linspace(0.06, 0.12, 3),
          height=np.linspace(0.2, 0.8, 5))
def build(C, ball1_x, ball2_x, ball1_r, ball2_r, height):
    if ball2_x <= ball1_x:
        raise Skip("the blue ball must be right of the green one (the task is symmetric)")
    green = C.add("dynamic ball", ball1_r, center_x=ball1_x * C.width, bottom=height * C.height)
    blue = C.add("dynamic ball", ball2_r, center_x=ball2_x * C.width, bottom=height * C.height)
    if blue.left - green.right < max(ball1_r, ball2_r) * C.width:
        raise Skip("the balls' edges are too close")
    if green.left <= 0 or blue.right >= C.width - 1:
        raise Skip("a ball touches the scene's side")
    C.set_goal(green, blue)
