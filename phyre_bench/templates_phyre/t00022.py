"""00022: the green ball touches the blue ball in the jar. Two static ramps (half the width each,
tilted `angle`) stand in the bottom corners, ending at 0.2 and 0.8 of the width, so that they
stick out past the side walls. A jar stands on the floor at jar_position + x_offset with the blue
ball in it (its bottom 10 px above the floor, its scale growing with the jar's); above it a short
static obstacle (90 px, tilted obstacle_angle) is centred at shift_right + x_offset, its bottom at
0.3 of the height or 4 radii above the jar, and the green ball floats a radius above the obstacle's
box, ball_offset in from its left end. Skipped: jars reaching more than 10 px right of the
obstacle."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

DEFAULT_SCALE = 0.5  # PHYRE's scale for a body its script gives none: the corner ramps


@template("00022", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          task_set="phyre", radius=np.linspace(5, 12, 5), jar_scale=np.linspace(0.20, 0.30, 4),
          jar_position=np.linspace(0.4, 0.6, 10), x_offset=np.linspace(0.0, 0.1, 2),
          angle=np.linspace(45, 60, 5), ball_offset=np.linspace(5, 15, 2),
          shift_right=np.linspace(0.4, 0.6, 3), obstacle_angle=np.linspace(-10, 10, 3))
def build(C, radius, jar_scale, jar_position, x_offset, angle, ball_offset, shift_right,
          obstacle_angle):
    C.add("static bar", DEFAULT_SCALE, angle=-angle, bottom=0, right=0.2 * C.width)
    C.add("static bar", DEFAULT_SCALE, angle=angle, bottom=0, left=0.8 * C.width)
    jar = C.add("dynamic jar", jar_scale, center_x=(jar_position + x_offset) * C.width, bottom=0)
    obstacle = C.add("static bar", 90 / C.width, angle=obstacle_angle,
                     center_x=(shift_right + x_offset) * C.width,
                     bottom=max(0.3 * C.height, jar.top + 4 * radius))
    if jar.right > obstacle.right + 10:
        raise Skip("the jar reaches too far right of the obstacle")
    blue = C.add("dynamic ball", 0.05 + jar_scale / 5, center_x=jar.center_x, bottom=10)
    green = C.add("dynamic ball", radius / C.width * 2, left=obstacle.left + ball_offset,
                  bottom=obstacle.top + radius)
    C.set_goal(green, blue)
