"""00012: the green ball touches the purple bar (the floor). "Plinko": the green ball (scale .1) hangs
at 90 % height, x .2–.5; below it 4 rows of small static black pegs (scale .04), each row a
jittered random walk (steps .05–.17 of the width plus angle noise) from the left edge, every other
row mirrored so it starts from the right edge; all drawn from a NumPy RNG seeded with `seed`. Our
choices: rows at 25/40/55/70 % height, ±45° angle noise folded back into a ±10 % band around the
row, and 4–8 pegs per row (not 3–7; pegs past the far edge are dropped), which gives the spec's
21–33 objects and its solve rates.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, template

PEG_SCALE = 0.04
ROW_HEIGHTS = (0.25, 0.40, 0.55, 0.70)
BAND = 0.1  # a row stays within this fraction of the height around its base line


@template("00012", SearchParams(exclude_trivial=True, diversify=False, max_search=500),
          seed=range(1000))
def build(C, seed):
    rng = np.random.RandomState(seed)
    ball_x = rng.uniform(0.2, 0.5)
    peg_r = int(PEG_SCALE * C.width / 2) + 0.5
    for row, row_y in enumerate(ROW_HEIGHTS):
        count = rng.randint(4, 9)
        x, y = peg_r, row_y * C.height
        for _ in range(count):
            if x > C.width - peg_r:
                break
            px = x if row % 2 == 0 else C.width - x
            C.add("static ball", PEG_SCALE, center_x=px, center_y=y)
            step = rng.uniform(0.05, 0.17) * C.width
            angle = math.radians(rng.uniform(-45, 45))
            if abs(y + step * math.sin(angle) - row_y * C.height) > BAND * C.height:
                angle = -angle  # keep the row inside its band
            x += step * math.cos(angle)
            y += step * math.sin(angle)
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    ball = C.add("dynamic ball", 0.1, center_x=ball_x * C.width, center_y=0.9 * C.height)
    C.set_goal(ball, floor)
