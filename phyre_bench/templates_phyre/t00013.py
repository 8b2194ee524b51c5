"""00013: branching pegs. The green ball hangs at 90 % height (centre), x drawn uniformly from
0.4–0.6 of the width; under it two chains of small static pegs grow from (0.7, 0.5), then from
(0.2, 0.5) of the scene. A chain walks with a random initial heading and a constant random turn
per step (0–36°), steps 0.05–0.2 long, until 15–29 of its pegs lie strictly inside the scene; once
a line is 3 pegs long it may (one in five) jump back to a random earlier peg, which it repeats, and
go on from there with a new heading and turn. Pegs at or above two ball heights below the ball are
dropped, and pegs outside the scene left out. Every draw comes from
``numpy.random.RandomState(seed)`` in PHYRE's order."""
import numpy as np

from phyre_bench.creator import SearchParams, template

from .pegs import peg_scene

PEG_SCALE = 0.05
JUMP_CHANCE = 0.2


def _chain(rng, start: tuple[float, float], top: float) -> list[tuple[float, float]]:
    """One chain's peg centres (fractions of the scene), duplicates of the pegs it jumps to kept."""
    heading, turn = rng.uniform() * 2 * np.pi, rng.uniform() * 2 * np.pi / 10
    pegs, line, inside = [start], 1, 0
    wanted = rng.randint(15, 30)
    while inside < wanted:
        if line >= 3 and rng.uniform() < JUMP_CHANCE:
            x, y = pegs[rng.choice(len(pegs))]
            line = 1
            heading, turn = rng.uniform() * 2 * np.pi, rng.uniform() * 2 * np.pi / 10
        else:
            line += 1
            length = rng.uniform(0.05, 0.2)
            heading += turn
            x = pegs[-1][0] + length * np.cos(heading)
            y = pegs[-1][1] + length * np.sin(heading)
        if y >= top:
            continue
        pegs.append((x, y))
        if 0 < x < 1 and 0 < y < 1:
            inside += 1
    return pegs


@template("00013", SearchParams(exclude_trivial=True, diversify=True, max_search=300),
          task_set="phyre", seed=range(300))
def build(C, seed):
    peg_scene(C, seed, (0.4, 0.6), PEG_SCALE,
              lambda rng, top: _chain(rng, (0.7, 0.5), top) + _chain(rng, (0.2, 0.5), top))
