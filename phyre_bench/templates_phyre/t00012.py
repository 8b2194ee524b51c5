"""00012: Plinko. The green ball hangs at 90 % height (centre), x drawn uniformly from 0.2–0.5 of the
width; under it four rows of small static pegs, at heights evenly spaced from 0.1 of the height up
to two ball heights below the ball, drawn top row first. Each row starts with a peg centred on the
left edge and walks 3–7 steps to the right (step 0.05–0.17 of the scene, heading 5° plus a normal
spread of 9°); the second and fourth rows are mirrored. Pegs outside the scene are left out. The
ball has to reach the floor. Every draw comes from ``numpy.random.RandomState(seed)`` in PHYRE's
order: the ball's x, then per row the step count, then per step its length and heading."""
import numpy as np

from phyre_bench.creator import SearchParams, template

from .pegs import peg_scene

ROWS = 4
PEG_SCALE = 0.04


def _row(rng, height: float) -> list[tuple[float, float]]:
    """One row of peg centres (fractions of the scene), from the left edge rightwards."""
    pegs = [(0.0, height)]
    for _ in range(rng.randint(3, 8)):
        length = rng.uniform(0.05, 0.17)
        heading = np.radians(5) + rng.normal() * 2 * np.pi / 40
        x, y = pegs[-1]
        # PHYRE's script also stops a row at 0.8 of the width in px, which a fraction never reaches
        pegs.append((x + length * np.cos(heading), y + length * np.sin(heading)))
    return pegs


def _rows(rng, top: float) -> list[tuple[float, float]]:
    """The four rows, top row first, the second and fourth mirrored."""
    pegs = []
    for i, height in enumerate(reversed(np.linspace(0.1, top, ROWS))):
        row = _row(rng, height)
        pegs += [(1 - x, y) for x, y in row] if i % 2 else row
    return pegs


@template("00012", SearchParams(exclude_trivial=True, diversify=False, max_search=500),
          task_set="phyre", seed=range(1000))
def build(C, seed):
    peg_scene(C, seed, (0.2, 0.5), PEG_SCALE, _rows)
