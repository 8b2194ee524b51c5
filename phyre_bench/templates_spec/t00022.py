"""00022: the green ball touches the blue ball. Static 45–60° ramps fill both bottom corners; a gray
dynamic jar stands on the floor near the centre with the blue ball inside, and a static obstacle bar
(90 px, tilted −10…+10°) sits above the jar with the green ball resting on it: get the green ball into
the jar. Choices where the spec is vague: the corner ramps have length .25, the blue ball scale .08;
the obstacle's centre is x offset (0 or .1 of the width) right of the jar's centre and at height
"obstacle shift" (.4–.6 of the height); the green ball sits ball-offset px left of the obstacle's centre.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, Skip, template
from phyre_bench.shapes import jar_dimensions

OBSTACLE = 90 / 256
BLUE = 0.08
RAMP = 0.25


@template("00022", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          radius=np.linspace(5, 12, 5), jar_scale=np.linspace(0.2, 0.3, 4),
          jar_x=np.linspace(0.4, 0.6, 10), x_offset=[0, 0.1], ramp_angle=np.linspace(45, 60, 5),
          ball_offset=[5, 15], obstacle_shift=[0.4, 0.5, 0.6], obstacle_angle=[-10, 0, 10])
def build(C, radius, jar_scale, jar_x, x_offset, ramp_angle, ball_offset, obstacle_shift,
          obstacle_angle):
    C.add("static bar", RAMP, angle=-ramp_angle, left=0, bottom=0)
    C.add("static bar", RAMP, angle=ramp_angle, right=C.width, bottom=0)
    jar = C.add("dynamic jar", jar_scale, center_x=jar_x * C.width, bottom=0)
    wall = jar_dimensions(jar_scale)[3]
    blue = C.add("dynamic ball", BLUE, center_x=jar.center_x, bottom=jar.bottom + wall)
    obstacle = C.add("static bar", OBSTACLE, angle=obstacle_angle,
                     center_x=(jar_x + x_offset) * C.width, center_y=obstacle_shift * C.height)
    if obstacle.bottom < max(0.3 * C.height, jar.top + 5):
        raise Skip("the obstacle must be well above the jar")
    # The green ball rests on the obstacle's top surface, ball_offset px left of its centre.
    a = math.radians(obstacle_angle)
    r = int(radius) + 0.5
    cx = obstacle.center_x - ball_offset
    surface = obstacle.center_y + C.width / 100 / math.cos(a) + (cx - obstacle.center_x) * math.tan(a)
    green = C.add("dynamic ball", radius / 128, center_x=cx, center_y=surface + r / math.cos(a) + 0.2)
    C.set_goal(green, blue)
