"""00005: the green ball touches the purple floor. A jar stands on the floor, or floats up to 20 %
of the height above it, its left edge at jar_x; the green ball hovers centred over it, its bottom
at 70–90 % height, and must be kept out of the jar. Jars that leave the scene are skipped."""
from phyre_bench.creator import SearchParams, Skip, template


@template("00005", SearchParams(diversify=True), task_set="phyre",
          jar_x=[k * 0.1 for k in range(2, 8)], jar_y=[k * 0.1 for k in range(3)],
          jar_scale=[k * 0.05 for k in range(3, 9)], ball_y=[k * 0.1 for k in range(7, 10)])
def build(C, jar_x, jar_y, jar_scale, ball_y):
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    jar = C.add("dynamic jar", jar_scale, bottom=floor.top + jar_y * C.height, left=jar_x * C.width)
    if jar.left < 0 or jar.right > C.width:
        raise Skip("the jar leaves the scene")
    ball = C.add("dynamic ball", 0.1, bottom=ball_y * C.height, center_x=jar.left + jar.width / 2)
    C.set_goal(ball, floor)
