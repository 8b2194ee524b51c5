"""00016: the green ball touches the small purple target in the floor (a launcher). The floor is
three static pieces: the target (a tenth of the width) has its left edge at target_position, a
short static blocker stands at its left, and five short static bars are stacked on the floor
piece to its right, a short static post on top. A static ramp (half the width, tilted down to the
right by `angle`, its bottom at 30 % height, its right end 0.1 of the width left of the blocker)
ends in a short launch bar tilted 10° up; two copies of the ramp, raised 6 and 10 ball radii,
shield it from above, and a static deflector (half the width, −30°) hangs right of the launch.
The green ball (radius `radius`) starts on the ramp, `buffer` of the width down from its upper
end; a gray ball of half its radius lies 4 radii further down, raised onto the launch bar if it
reaches it."""
import math

import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

TARGET_SCALE = 0.1
DEFAULT_SCALE = 0.5  # PHYRE's scale for a body its script gives none: the ramp, shields


@template("00016", SearchParams(exclude_trivial=True, diversify=True, max_search=900),
          task_set="phyre", target_position=np.linspace(0.35, 0.65, 10),
          radius=np.linspace(5, 12, 5), buffer=np.linspace(0.0, 0.1, 3),
          angle=np.linspace(30, 50, 6))
def build(C, target_position, radius, buffer, angle):
    floor_left = C.add("static bar", target_position, bottom=0, left=0)
    target = C.add("static bar", TARGET_SCALE, bottom=0, left=floor_left.right)
    base = C.add("static bar", 1 - TARGET_SCALE - target_position, bottom=0, left=target.right)
    blocker = C.add("static bar", 0.1, bottom=0, angle=90, right=target.left)
    for _ in range(5):
        base = C.add("static bar", 0.1, bottom=base.top, left=base.left)
    ramp_right = blocker.left - 0.1 * C.width
    ramp = C.add("static bar", DEFAULT_SCALE, angle=-angle, bottom=0.3 * C.height,
                 right=ramp_right)
    launch = C.add("static bar", 0.1, angle=10, bottom=ramp.bottom,
                   left=ramp.right - 0.02 * C.width)
    shield = C.add("static bar", DEFAULT_SCALE, angle=-angle,
                   bottom=0.3 * C.height + 6 * radius, right=ramp_right)
    C.add("static bar", DEFAULT_SCALE, angle=-angle, bottom=0.3 * C.height + 10 * radius,
          right=ramp_right)
    C.add("static bar", 0.1, angle=90, left=base.left, bottom=base.top)
    C.add("static bar", 0.5, angle=-30, top=shield.bottom + 0.1 * C.height, left=launch.right)
    slope = math.tan(math.radians(angle))

    def ramp_height(x: float) -> float:
        """The height of the ramp's lower edge line at x."""
        return ramp.bottom + (ramp.right - x) * slope

    start = max(0.05 * C.width, ramp.left + 0.01 * C.width) + buffer * C.width
    ball = C.add("dynamic ball", radius / C.width * 2, center_x=start + radius,
                 center_y=ramp_height(start) + 1.7 * radius)
    gray_x = ball.center_x + 4 * radius
    gray = C.add("dynamic ball", radius / C.width, center_x=gray_x,
                 center_y=ramp_height(gray_x) + 2.6 * radius)
    if gray.right >= launch.left:
        gray.set(bottom=max(launch.top, gray.bottom))
    if ball.right - ball.left >= target.right - target.left:
        raise Skip("the ball is as wide as the target")
    C.set_goal(ball, target)
