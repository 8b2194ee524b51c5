"""00010: the green ball touches the purple bar. A valley of two full-length static arms: the purple
right arm rises at right_bar_angle from center_point (its box's bottom 2 px below the floor), the
left arm meets it, bar_angle steeper; both then slide sideways until the right arm reaches the right
edge (or else the left arm the left edge). A jar tilted like the left arm starts near the ceiling
(top at H − offset), 5 px clear of the left arm at its lower (or upper) end's height, and falls;
the ball sits at the jar's centre. A static bar lies along the left arm up to the jar's height
(PHYRE's script measures the jar's clearance with it; it stays in the scene). Nothing is skipped."""
import numpy as np

from phyre_bench.creator import SearchParams, template

CLEARANCE = 5  # px between the jar and the left arm


@template("00010", SearchParams(exclude_trivial=True, diversify=True, max_search=540),
          task_set="phyre", right_bar_angle=np.linspace(10, 50, 6),
          center_point=np.linspace(0.2, 0.6, 6), bar_angle=np.linspace(75, 105, 5),
          jar_vertical_top_offset=np.linspace(15, 35, 3))
def build(C, right_bar_angle, center_point, bar_angle, jar_vertical_top_offset):
    right_arm = C.add("static bar", 1.0, angle=right_bar_angle, left=center_point * C.width,
                      bottom=-2)
    left_angle = right_bar_angle - bar_angle
    left_arm = C.add("static bar", 1.0, angle=left_angle, right=right_arm.left, bottom=-2)
    shift = 0.0
    if right_arm.right < C.width:
        shift = C.width - right_arm.right
    elif left_arm.left > 0:
        shift = -left_arm.left
    for arm in (right_arm, left_arm):
        arm.set(left=arm.left + shift)
    jar = C.add("dynamic jar", 0.2, angle=left_angle, left=CLEARANCE,
                top=C.height - jar_vertical_top_offset)
    overhangs = abs(left_angle) > 90  # the left arm leans over the valley: its top end is nearer
    reach = jar.top if overhangs else jar.bottom
    along = C.add("static bar", (reach - left_arm.bottom) / (left_arm.top - left_arm.bottom),
                  angle=left_angle, right=left_arm.right, bottom=left_arm.bottom)
    arm_x = along.right if overhangs else along.left
    jar.set(left=max(jar.left, arm_x + CLEARANCE))
    # The centre keywords come last in the placement order, so they decide where the ball is.
    ball = C.add("dynamic ball", 0.08, center_x=jar.center_x, center_y=jar.center_y,
                 right=0.8 * C.width, bottom=0.9 * C.height)
    C.set_goal(ball, right_arm)
