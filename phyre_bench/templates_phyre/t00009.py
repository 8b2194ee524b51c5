"""00009: the green bar touches the purple bar (the floor). A static platform (the "obstacle", its
left edge at obstacle_x) floats at 20–50 % height; a green bar stands upright on its end that faces
the wider free side of the scene (the right end when both are as wide), and a full-width static
ceiling sits 20 % of the height above the bar's top. Topple the bar off onto the floor."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00009", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          task_set="phyre", obstacle_width=np.linspace(0.4, 0.6, 4),
          obstacle_x=np.linspace(0, 1, 64), bar_scale=np.linspace(0.2, 0.3, 2),
          platform_y=np.linspace(0.2, 0.5, 5))
def build(C, obstacle_width, obstacle_x, bar_scale, platform_y):
    if obstacle_x + obstacle_width > 1.0:
        raise Skip("the platform sticks out of the scene")
    platform = C.add("static bar", obstacle_width, left=obstacle_x * C.width,
                     bottom=platform_y * C.height)
    bar = C.add("dynamic bar", bar_scale, angle=90, bottom=platform.top)
    if platform.left > C.width - platform.right:
        bar.set(left=platform.left)
    else:
        bar.set(right=platform.right)
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    C.add("static bar", 1.0, left=0, bottom=bar.top + 0.2 * C.height)
    C.set_goal(bar, floor)
