"""00013: the green ball touches the purple bar (the floor). Like 00012, but the static black pegs
(scale .05) form two random branching chains grown from (.2, .5) and (.7, .5) of the scene, 15–30
pegs each, all below the green ball (scale .1, 90 % height, x .4–.6); all drawn from a NumPy RNG
seeded with `seed`. Our choices: a chain is a jittered random walk to the right (steps .05–.17 of
the width as in 00012, heading within ±30° of horizontal) that restarts from a random earlier peg
with probability .3 per peg; pegs keep clear of each other, the floor and the ball, so pegs that do
not fit are left out (24–46 objects instead of the spec's 36–61). Both chains grow the same way, so
the area left of the first root stays open and the ball has a way down.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, template

PEG_SCALE = 0.05
BALL_SCALE = 0.1
ROOTS = ((0.2, 0.5), (0.7, 0.5))
STEP_RANGE = (0.05, 0.17)  # of the width, as in 00012
BRANCH_P = 0.3  # chance that the next peg restarts from a random earlier peg of its chain
TURN = 45  # degrees of heading change per step
MAX_TILT = 30  # degrees: headings stay within this of horizontal (rightwards)
CLEARANCE = 14.0  # px between a new peg's centre and every peg but its parent
MAX_TRIES = 50  # placement attempts per peg


@template("00013", SearchParams(exclude_trivial=True, diversify=True, max_search=300),
          seed=range(300))
def build(C, seed):
    rng = np.random.RandomState(seed)
    ball_x = rng.uniform(0.4, 0.6) * C.width
    ball_y = 0.9 * C.height
    ball_r = int(BALL_SCALE * C.width / 2) + 0.5
    peg_r = int(PEG_SCALE * C.width / 2) + 0.5
    top = ball_y - ball_r - peg_r - 4  # pegs stay below the ball
    low = 5.12 + peg_r + 8  # and clear of the floor
    pegs = []

    def free(x, y, parent):
        return (peg_r <= x <= C.width - peg_r and low <= y <= top
                and all(math.hypot(x - px, y - py) >= CLEARANCE
                        for px, py in pegs if (px, py) != parent))

    for root_x, root_y in ROOTS:
        tip = (root_x * C.width, root_y * C.height)
        chain = [tip]
        pegs.append(tip)
        heading = rng.uniform(-MAX_TILT / 2, MAX_TILT / 2)
        count = rng.randint(15, 31)
        for _ in range(MAX_TRIES * count):
            if len(chain) >= count:
                break
            if rng.rand() < BRANCH_P:  # branch off a random peg of the chain
                tip = chain[rng.randint(len(chain))]
                heading = rng.uniform(-MAX_TILT / 2, MAX_TILT / 2)
            heading = min(max(heading + rng.uniform(-TURN, TURN), -MAX_TILT), MAX_TILT)
            step = rng.uniform(*STEP_RANGE) * C.width
            x = tip[0] + step * math.cos(math.radians(heading))
            y = tip[1] + step * math.sin(math.radians(heading))
            if free(x, y, tip):
                tip = (x, y)
                chain.append(tip)
                pegs.append(tip)
    for x, y in pegs:
        C.add("static ball", PEG_SCALE, center_x=x, center_y=y)
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    ball = C.add("dynamic ball", BALL_SCALE, center_x=ball_x, center_y=ball_y)
    C.set_goal(ball, floor)
