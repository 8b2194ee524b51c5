"""00014: the green ball touches the floor half on the far side of a divider. The floor is two static
halves; a static divider hangs from the top edge (its left edge at the middle); the green ball hangs
at 30–70 % height above one half, at hole_left from its side, with a static post standing on the
scene's bottom edge under the ball's inner edge."""
import numpy as np

from phyre_bench.creator import SearchParams, template


@template("00014", SearchParams(exclude_trivial=True, diversify=True, max_search=640),
          task_set="phyre", hole_left=np.linspace(0.1, 0.3, 8), height=np.linspace(0.3, 0.7, 8),
          ball_size=np.linspace(0.05, 0.15, 5), left=[True, False])
def build(C, hole_left, height, ball_size, left):
    center = hole_left if left else 1 - hole_left
    ball = C.add("dynamic ball", ball_size, center_x=center * C.width, bottom=height * C.height)
    C.add("static bar", 0.75 * hole_left, angle=90, center_x=ball.right if left else ball.left,
          bottom=0)
    C.add("static bar", 0.7, angle=90, left=C.width / 2, top=C.height)
    left_half = C.add("static bar", 0.5, bottom=0, left=0)
    right_half = C.add("static bar", 0.5, bottom=0, left=left_half.right)
    C.set_goal(ball, right_half if left else left_half)
