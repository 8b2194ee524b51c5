"""00002: the green ball touches the purple floor. A static obstacle bar hangs at 30–70 % height;
the green ball is dropped centred over it, its bottom at 90 % height: it has to be knocked past
the obstacle's end."""
from phyre_bench.creator import SearchParams, Skip, template


@template("00002", SearchParams(exclude_trivial=True, diversify=True), task_set="phyre",
          obstacle_width=[k * 0.1 for k in range(1, 8)], obstacle_x=[k * 0.1 for k in range(11)],
          obstacle_y=[k * 0.1 for k in range(3, 8)])
def build(C, obstacle_width, obstacle_x, obstacle_y):
    if obstacle_x + obstacle_width > 1.0:
        raise Skip("the obstacle sticks out on the right")
    obstacle = C.add("static bar", obstacle_width, left=obstacle_x * C.width,
                     bottom=obstacle_y * C.height)
    ball = C.add("dynamic ball", 0.1, center_x=obstacle_x * C.width + obstacle.width / 2,
                 bottom=0.9 * C.height)
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    C.set_goal(ball, floor)
