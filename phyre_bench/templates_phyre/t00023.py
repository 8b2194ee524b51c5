"""00023: the green ball touches the blue ball in the jar (a see-saw launcher). Two static steps
(0.3 of the width): the left one at left_side, the right one tilted jar_angle against the right
wall; the lower step's bottom is at step_base of the height and the other's step_diff higher (the
sign of step_diff says which). On the left step's left end sits a big dynamic ball, a dynamic lever
on top of it (its left edge at 5 px) and the green ball at the lever's left end; a static ball
hangs from the top edge above the big ball. An upright jar stands on the right step's box, its
right edge at jar_right, with the blue ball in it (10 px above the jar's bottom, its scale growing
with the jar's). Small jars go only with small height differences, large jars only with the right
step much higher."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

STEEP = 0.19  # the height difference that parts small jars from large ones


# PHYRE's 10,000-action budget, as in the shipped 00023: solve rates here are ~0.001, below what
# 2,000 actions can tell from zero; a candidate without a solve in 2,000 still gives up.
@template("00023", SearchParams(exclude_trivial=True, diversify=True, max_search=1000,
                               budget=10000, give_up=2000), task_set="phyre",
          step_diff=np.linspace(-0.3, 0.3, 10), step_base=np.linspace(0.01, 0.1, 2),
          jar_scale=np.linspace(0.15, 0.3, 3), jar_right=np.linspace(0.9, 0.98, 3),
          jar_angle=np.linspace(-10, 10, 13), left_side=np.linspace(0.05, 0.2, 5))
def build(C, step_diff, step_base, jar_scale, jar_right, jar_angle, left_side):
    if step_diff > 0:
        left_height, right_height = step_base, step_base + step_diff
    else:
        left_height, right_height = step_base - step_diff, step_base
    if jar_scale < STEEP and abs(step_diff) > STEEP:
        raise Skip("a small jar with a large height difference")
    if jar_scale > 0.26 and (abs(step_diff) < STEEP or step_diff < -STEEP):
        raise Skip("a large jar without the right step much higher")
    left_step = C.add("static bar", 0.3, bottom=left_height * C.height, left=left_side * C.width)
    pivot = C.add("dynamic ball", 0.15, bottom=left_step.top, left=left_step.left)
    lever = C.add("dynamic bar", 0.4, bottom=pivot.top, left=5)
    green = C.add("dynamic ball", 0.05, bottom=lever.top, left=0.02 * C.width)
    C.add("static ball", 0.1, top=C.height, center_x=pivot.center_x)
    right_step = C.add("static bar", 0.3, angle=jar_angle, bottom=right_height * C.height,
                       right=C.width)
    jar = C.add("dynamic jar", jar_scale, bottom=right_step.top, right=jar_right * C.width)
    blue = C.add("dynamic ball", 0.05 + jar_scale / 8, center_x=jar.center_x, bottom=jar.bottom + 10)
    C.set_goal(green, blue)
