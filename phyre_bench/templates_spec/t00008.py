"""00008: make the green ball touch the purple jar. A staircase of 5 short static bars (length .14, tilted
-5 degrees) steps down from the upper left to the lower right (top step at 80 % height, total drop .4-.6 of
the height); a static purple jar (scale .3 or .4) stands on the floor aligned with the left or right end of
one of steps 1-4, between two vertical static guard bars as tall as the jar; the small green ball (scale
.05) starts at the top at x .1-.9. The spec does not place the steps horizontally: here they are spread
evenly over the full width (about 19 px apart); layouts where the jar or a guard hits a step are skipped.
"""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

N_STEPS = 5
STEP_SCALE = 0.14
STEP_ANGLE = -5.0
CLEARANCE = 1.0  # px between the jar (or a guard) and a step above it


def _boxes_overlap(a, b, margin):
    return (a.left < b.right + margin and b.left < a.right + margin
            and a.bottom < b.top + margin and b.bottom < a.top + margin)


@template("00008", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          ball_x=np.linspace(0.1, 0.9, 10), y_span=np.linspace(0.4, 0.6, 10),
          target_step=[1, 2, 3, 4], jar_scale=[0.3, 0.4], align=["left", "right"])
def build(C, ball_x, y_span, target_step, jar_scale, align):
    spacing = (1 - STEP_SCALE) / (N_STEPS - 1) * C.width
    steps = [C.add("static bar", STEP_SCALE, angle=STEP_ANGLE, left=i * spacing,
                   top=(0.8 - i * y_span / (N_STEPS - 1)) * C.height)
             for i in range(N_STEPS)]
    step = steps[target_step]
    if align == "left":
        jar = C.add("static jar", jar_scale, left=step.left, bottom=0)
    else:
        jar = C.add("static jar", jar_scale, right=step.right, bottom=0)
    guards = [C.add("static bar", jar_scale, angle=90, right=jar.left, bottom=0),
              C.add("static bar", jar_scale, angle=90, left=jar.right, bottom=0)]
    if guards[0].left < 0 or guards[1].right > C.width:
        raise Skip("a guard is outside the scene")
    for obj in [jar] + guards:
        if any(_boxes_overlap(obj, s, CLEARANCE) for s in steps):
            raise Skip("the jar or a guard hits a step")
    ball = C.add("dynamic ball", 0.05, center_x=ball_x * C.width, top=C.height)
    C.set_goal(ball, jar)
