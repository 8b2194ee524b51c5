"""00019: the green ball touches the purple bar. Two dynamic balls hang in one vertical column, the green
one at 90 % of the height and a gray one lower (70 % or 50 %); the full-width black floor carries a
small purple target bar fenced by two tiny vertical posts, and the green ball has to land on the target.
To reach the spec's 7 objects the black floor is two pieces flanking the target (all three lie on
y = 0); the posts stand on the floor just outside the target's ends; column and target x are centres.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00019", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          ball_x=np.linspace(0, 1, 128), target_x=np.linspace(0, 1, 128), target_size=[0.1, 0.2],
          lower_y=[0.7, 0.5])
def build(C, ball_x, target_x, target_size, lower_y):
    target = C.add("static bar", target_size, center_x=target_x * C.width, bottom=0)
    post_left = C.add("static bar", 0.02, angle=90, right=target.left, bottom=target.top)
    post_right = C.add("static bar", 0.02, angle=90, left=target.right, bottom=target.top)
    if post_left.left < 0 or post_right.right > C.width:
        raise Skip("the target does not fit in the scene")
    C.add("static bar", post_left.right / C.width, left=0, bottom=0)
    C.add("static bar", (C.width - post_right.left) / C.width, right=C.width, bottom=0)
    green = C.add("dynamic ball", 0.1, center_x=ball_x * C.width, center_y=0.9 * C.height)
    C.add("dynamic ball", 0.1, center_x=ball_x * C.width, center_y=lower_y * C.height)
    C.set_goal(green, target)
