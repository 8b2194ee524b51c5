"""00008: the green ball touches the purple jar. A staircase of five short static bars descends to
the right: bar i is placed with its top at 0.8 H − (i/5)·y_span·H and its left edge at i/5 of the
width, then tilted −5° about its centre. A static jar stands on the floor under step target_index,
flush with its left or right end, between two vertical static guards as tall as the jar. The ball
falls from the top edge. Skipped: jars reaching above the lowest step, right guards outside the
scene, and balls wholly right of the jar."""
import numpy as np

from phyre_bench.creator import SearchParams, Skip, template

STEPS = 5
STEP_SCALE = 0.7 / STEPS  # 0.7 of the width over five steps leaves gaps between them


@template("00008", SearchParams(exclude_trivial=True, diversify=True, max_search=1000),
          task_set="phyre", ball_x=np.linspace(0.1, 0.9, 10), ball_scale=np.linspace(0.05, 0.1, 1),
          y_span=np.linspace(0.4, 0.6, 10), target_index=np.arange(1, STEPS),
          jar_scale=np.linspace(0.3, 0.4, 2), align=["left", "right"])
def build(C, ball_x, ball_scale, y_span, target_index, jar_scale, align):
    steps = []
    for i in range(STEPS):
        step = C.add("static bar", STEP_SCALE, top=(0.8 - i / STEPS * y_span) * C.height,
                     left=i / STEPS * C.width)
        steps.append(step.set(angle=-5))  # after placing it: tilted about its centre
    jar = C.add("static jar", jar_scale, bottom=0)
    if jar.top > steps[-1].bottom:
        raise Skip("the jar reaches above the lowest step")
    if align == "right":
        jar.set(right=steps[int(target_index)].right)
    else:
        jar.set(left=steps[int(target_index)].left)
    C.add("static bar", jar_scale, bottom=0, right=jar.left, angle=90)
    right_guard = C.add("static bar", jar_scale, bottom=0, left=jar.right, angle=90)
    if right_guard.right > C.width:
        raise Skip("the right guard is outside the scene")
    ball = C.add("dynamic ball", ball_scale, top=C.height, center_x=ball_x * C.width)
    if ball.left > jar.right:
        raise Skip("the ball is wholly right of the jar")
    C.set_goal(ball, jar)
