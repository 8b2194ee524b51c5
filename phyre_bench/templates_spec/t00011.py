"""00011: the green ball touches the purple bar. Two static inclined bars at different heights: the
purple one (length 1 - L) is flush with the right wall, bottom at 10–50 % height, rising to the
right, so its lower end is a cliff in mid-scene; the black one (length L) is flush with the left
wall, 20 % higher, falling to the right. The green ball (scale .1) drops from 90 % height (its
centre) and has to stay on the purple bar for 3 s instead of rolling off the cliff.
"""
import numpy as np

from phyre_bench.creator import SearchParams, template


@template("00011", SearchParams(exclude_trivial=False, diversify=True, max_search=1000),
          bar_y=np.linspace(0.1, 0.5, 10), ball_x=np.linspace(0.2, 0.8, 10),
          left_angle=np.linspace(15, 30, 5), right_angle=np.linspace(15, 30, 5),
          left_length=np.linspace(0.2, 0.8, 4))
def build(C, bar_y, ball_x, left_angle, right_angle, left_length):
    purple = C.add("static bar", 1.0 - left_length, angle=right_angle, right=C.width,
                   bottom=bar_y * C.height)
    C.add("static bar", left_length, angle=-left_angle, left=0, bottom=(bar_y + 0.2) * C.height)
    ball = C.add("dynamic ball", 0.1, center_x=ball_x * C.width, center_y=0.9 * C.height)
    C.set_goal(ball, purple)
