"""00011: the green ball touches the purple bar. Two static inclined bars at different heights: the
purple one (length 1 - length_left, tilted by angle_left) rises to the right and sticks out 1 % past
the right wall, its bottom at 10–50 % height, so its lower end is a cliff in mid-scene; the black
one (length_left, tilted by angle_right) falls to the right from 1 % past the left wall, 20 % higher.
The ball, its bottom at 90 % height, has to stay on the purple bar. Balls that start over a black
bar reaching above 90 % height are skipped."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00011", SearchParams(exclude_trivial=False, diversify=True, max_search=1000),
          task_set="phyre", bar_y=np.linspace(0.1, 0.5, 10), ball_x=np.linspace(0.2, 0.8, 10),
          angle_left=np.linspace(15, 30, 5), angle_right=np.linspace(15, 30, 5),
          length_left=np.linspace(0.2, 0.8, 4))
def build(C, bar_y, ball_x, angle_left, angle_right, length_left):
    purple = C.add("static bar", 1 - length_left, angle=angle_left, bottom=bar_y * C.height,
                   right=1.01 * C.width)
    black = C.add("static bar", length_left, angle=-angle_right, bottom=(bar_y + 0.2) * C.height,
                  left=-0.01 * C.width)
    ball = C.add("dynamic ball", 0.1, center_x=ball_x * C.width, bottom=0.9 * C.height)
    if ball.left < black.right and black.top > 0.9 * C.height:
        raise Skip("the ball starts over the black bar")
    C.set_goal(ball, purple)
