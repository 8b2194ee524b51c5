"""A 5×5 picture of the first task of every template: docs/templates.png.
  python bench/template_gallery.py [--out docs/templates.png]
"""
import argparse

import numpy as np
from PIL import Image

from phyre_bench.render import to_rgb
from phyre_bench.taskset import load_tasks
from phyre_bench.world import initial_frame

TILE, PAD = 256, 6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/templates.png")
    args = ap.parse_args()
    first = {}
    for task_id, task in load_tasks().items():
        first.setdefault(task.template_id, task)
    grid = np.full((5 * (TILE + PAD) + PAD, 5 * (TILE + PAD) + PAD, 3), 120, np.uint8)
    for k, (template_id, task) in enumerate(sorted(first.items())):
        r, c = divmod(k, 5)
        y, x = PAD + r * (TILE + PAD), PAD + c * (TILE + PAD)
        grid[y:y + TILE, x:x + TILE] = to_rgb(initial_frame(task))
    Image.fromarray(grid).save(args.out)
    print(f"wrote {args.out}: {len(first)} templates")


if __name__ == "__main__":
    main()
