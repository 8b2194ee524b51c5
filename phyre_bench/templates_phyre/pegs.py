"""What PHYRE's two seeded peg templates (00012, 00013) share: the green ball drawn first, the pegs
grown below it by the template's own generator, those inside the scene kept, and the floor."""
from typing import Callable

import numpy as np


def peg_scene(C, seed: int, ball_x: tuple[float, float], peg_scale: float,
              grow: Callable[[np.random.RandomState, float], list[tuple[float, float]]]) -> None:
    """Build the scene for ``seed``: the ball's x uniform in ``ball_x`` (of the width, its centre
    at 90 % height), then ``grow(rng, top)``'s peg centres (fractions of the scene; ``top`` is two
    ball heights below the ball) as static balls where they lie inside the scene."""
    rng = np.random.RandomState(seed=seed)
    ball = C.add("dynamic ball", 0.1, center_x=rng.uniform(*ball_x) * C.width,
                 center_y=0.9 * C.height)
    for x, y in grow(rng, (ball.bottom - 2 * ball.height) / C.height):
        if 0 <= x <= 1 and 0 <= y <= 1:
            C.add("static ball", peg_scale, center_x=x * C.width, center_y=y * C.height)
    floor = C.add("static bar", 1.0, bottom=0, left=0)
    C.set_goal(ball, floor)
