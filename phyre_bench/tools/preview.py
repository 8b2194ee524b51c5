"""Developer preview of a template: a PNG grid of its first candidates and a quick random-action
solve-rate estimate.  python -m phyre_bench.tools.preview 00007 --n 12 --actions 300 --png out.png
"""
import argparse
import itertools

import numpy as np

from phyre_bench.constants import SOLVED, TASK_SET
from phyre_bench.render import to_rgb
from phyre_bench.taskset import buildable_candidates, templates_of
from phyre_bench.world import initial_frame, simulate, valid_mask


def _rounded(params: dict) -> dict:
    return {k: v if isinstance(v, str) else round(float(v), 3) for k, v in params.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("template")
    ap.add_argument("--n", type=int, default=12, help="candidates to show")
    ap.add_argument("--actions", type=int, default=200, help="random valid actions per candidate")
    ap.add_argument("--png", default=None)
    ap.add_argument("--count", action="store_true", help="count all buildable candidates")
    args = ap.parse_args()
    tpl = templates_of(TASK_SET)[args.template]  # `phyre-ros --task-set` or its variable picks
    print(f"{args.template}: {len(tpl.candidates())} grid combinations")
    if args.count:
        print("buildable:", sum(1 for _ in buildable_candidates(tpl)))
    rng = np.random.RandomState(0)
    pool = rng.rand(20 * args.actions + 100, 3)
    images = []
    for number, params, task in itertools.islice(buildable_candidates(tpl), args.n):
        mask = valid_mask(task, pool)
        valid = pool[mask][: args.actions]
        solved = sum(simulate(task, a).status == SOLVED for a in valid)
        print(f"{task.task_id} objects={len(task.objects)} {task.description}; "
              f"valid share={mask.mean():.2f} solved {solved}/{len(valid)} "
              f"params={_rounded(params)}")
        images.append(to_rgb(initial_frame(task)))
    if args.png and images:
        from PIL import Image
        cols = 4
        rows = (len(images) + cols - 1) // cols
        grid = np.full((rows * 260, cols * 260, 3), 128, np.uint8)
        for k, im in enumerate(images):
            r, c = divmod(k, cols)
            grid[r * 260 + 2:r * 260 + 258, c * 260 + 2:c * 260 + 258] = im
        Image.fromarray(grid).save(args.png)
        print("wrote", args.png)


if __name__ == "__main__":
    main()
