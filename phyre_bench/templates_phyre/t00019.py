"""00019: the green ball touches the purple target. Two balls hang one above the other at ball_x
(the upper one's bottom at 90 % height, the lower one's at lower_ball_y); a purple target lies on a
full-width black floor at target_x, a thin static post standing on each of its ends and a third
post, a copy of the one on the side towards the green ball, on top of it. Only balls at the right
edge are skipped, so some balls start partly outside the scene, as in PHYRE."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

POST_SCALE = 0.02


@template("00019", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          task_set="phyre", ball_x=np.linspace(0, 1, 128), target_x=np.linspace(0, 1, 128),
          target_size=np.linspace(0.1, 0.2, 2), lower_ball_y=[0.7, 0.5])
def build(C, ball_x, target_x, target_size, lower_ball_y):
    green = C.add("dynamic ball", 0.1, center_x=ball_x * C.width, bottom=0.9 * C.height)
    C.add("dynamic ball", 0.1, center_x=ball_x * C.width, bottom=lower_ball_y * C.height)
    if green.left >= C.width - 3:
        raise Skip("the balls are at the right edge")
    floor = C.add("static bar", 1.0, left=0, angle=0, bottom=0)
    target = C.add("static bar", target_size, center_x=target_x * C.width, bottom=floor.top)
    C.add("static bar", POST_SCALE, right=target.left, angle=90, bottom=target.top)
    C.add("static bar", POST_SCALE, left=target.right, angle=90, bottom=target.top)
    if target.left < green.left:
        C.add("static bar", POST_SCALE, right=target.left, angle=90, bottom=target.top)
    else:
        C.add("static bar", POST_SCALE, left=target.right, angle=90, bottom=target.top)
    C.set_goal(green, target)
