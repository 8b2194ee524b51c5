"""00009: the green bar touches the purple bar (the floor). A static horizontal platform floats at
20–50 % height; a green bar stands upright on the platform end that faces the wider free side of
the scene, and a full-width static ceiling sits 20 % of the height above the bar's top. Topple the
bar off the platform onto the purple floor. The platform x is its left edge (combinations with the
platform sticking out on the right are skipped).
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template


@template("00009", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          platform_x=np.linspace(0, 1, 64), platform_width=np.linspace(0.4, 0.6, 4),
          bar_length=[0.2, 0.3], platform_y=np.linspace(0.2, 0.5, 5))
def build(C, platform_x, platform_width, bar_length, platform_y):
    if platform_x + platform_width > 1.0 + 1e-9:
        raise Skip("the platform sticks out of the scene")
    platform = C.add("static bar", platform_width, left=platform_x * C.width,
                     bottom=platform_y * C.height)
    bar = C.add("dynamic bar", bar_length, angle=90, bottom=platform.top)
    if C.width - platform.right > platform.left:
        bar.set(right=platform.right)
    else:
        bar.set(left=platform.left)
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    C.add("static bar", 1.0, left=0, bottom=bar.top + 0.2 * C.height)
    C.set_goal(bar, floor)
