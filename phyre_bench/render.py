"""Rasteriser to colour codes without antialiasing (spec §6.2), and RGB export for people.

Row index = y (row 0 is the floor). Polygons are scan-line filled at pixel-centre height, span ends
rounded half-to-even like C's ``lrint``; circles cover pixels with (x − cx)² + (y − cy)² ≤ r² after
shifting the centre by −0.5 px.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import native
from .constants import COLOR_RGB, SCENE_SIZE


def check_resolution(resolution: int) -> int:
    """``resolution`` if it is a frame size this renderer draws (a divisor of 256), else ValueError."""
    if not isinstance(resolution, (int, np.integer)) or resolution < 1 or SCENE_SIZE % resolution:
        raise ValueError(f"resolution must divide {SCENE_SIZE}, not {resolution}")
    return int(resolution)


class Canvas:
    """A frame of colour codes at ``resolution`` px (a divisor of 256). Below 256 it holds exactly the
    256-px frame's pixel [step // 2 :: step] of every step × step block (what
    ``phyre_learning.frames.downsample`` keeps): the same span rules, evaluated only on those rows
    and columns."""

    def __init__(self, resolution: int = SCENE_SIZE):
        check_resolution(resolution)
        self.step = SCENE_SIZE // resolution
        self.offset = self.step // 2
        self.image = np.zeros((resolution, resolution), dtype=np.uint8)
        # The draw rank of the shape that painted each pixel (-1: none), so that shapes drawn later
        # with lower ranks stay underneath: a scene's static layer is painted once, the moving
        # shapes into copies of it.
        self.ranks = np.full((resolution, resolution), -1, dtype=np.int16)

    def copy(self) -> "Canvas":
        out = Canvas.__new__(Canvas)
        out.step, out.offset = self.step, self.offset
        out.image, out.ranks = self.image.copy(), self.ranks.copy()
        return out

    def draw(self, parts, color: int) -> None:
        """Draw world parts (see ``shapes.world_parts``) in ``color``; later draws overwrite."""
        self.draw_all([(parts, color)])

    def draw_all(self, items, ranks=None) -> None:
        """Draw (parts, color) items; where they overlap, the one of highest rank shows, also over
        what earlier draws left with lower ranks. ``ranks`` (one per item, increasing) defaults to
        after everything drawn so far, in order: as ``draw`` one after the other would."""
        if ranks is None:
            after = int(self.ranks.max()) + 1
            ranks = range(after, after + len(items))
        _paint_frames(self.image[None], self.ranks, self.step, self.offset,
                      shapes_of([items], ranks), update_ranks=True)

    def draw_frames(self, shapes: Shapes, frames: int, out: np.ndarray | None = None
                    ) -> np.ndarray:
        """``frames`` frames, each this canvas with its ``shapes`` (``Shapes.frame``) drawn over it
        at their ranks (as ``draw_all`` on a copy would draw them) → F×R×R colour codes, drawn
        into ``out`` (a C-contiguous F×R×R uint8 array) when given. The spans of all frames are
        computed and painted together: numpy's per-call cost, not the pixels, dominates a frame
        of a few small shapes."""
        if out is None:
            out = np.repeat(self.image[None], frames, axis=0)
            _paint_frames(out, self.ranks, self.step, self.offset, shapes)
            return out
        if len(out) != frames:
            raise ValueError(f"cannot draw {frames} frames into an array of {len(out)}")
        return self.draw_frames_at(shapes, out, slice(None))

    def draw_frames_at(self, shapes: Shapes, out: np.ndarray, frame_ids) -> np.ndarray:
        """``draw_frames`` into some frames of ``out`` (a C-contiguous F×R×R uint8 array): the
        frames ``frame_ids`` (indices or a slice) become this canvas with the ``shapes`` of each
        drawn over it; ``shapes.frame`` indexes ``out``. The other frames are left as they are."""
        if out.ndim != 3 or out.shape[1:] != self.image.shape or out.dtype != np.uint8 \
                or not out.flags.c_contiguous:
            raise ValueError(f"cannot draw {self.image.shape} frames into a {out.dtype} "
                             f"array of shape {out.shape}")
        out[frame_ids] = self.image
        _paint_frames(out, self.ranks, self.step, self.offset, shapes)
        return out


@dataclass
class Shapes:
    """What the painter paints, as arrays: the polygons, then the circles, each with its frame, draw
    rank and colour; the polygons' vertex counts and vertices (x, y, one polygon after the other);
    the circles' x, y and radius."""

    frame: np.ndarray  # int, polygons then circles
    rank: np.ndarray
    color: np.ndarray
    counts: np.ndarray  # int, per polygon
    points: np.ndarray  # float64, V×2
    circles: np.ndarray  # float64, C×3


def shapes_of(frames_items, ranks) -> Shapes:
    """``Shapes`` of each frame's (parts, color) items (see ``shapes.world_parts``), one rank per
    item; items of colour 0 (the background) are left out."""
    polygons, polygon_points, circles, circle_shapes = [], [], [], []
    for frame, items in enumerate(frames_items):
        for (parts, color), rank in zip(items, ranks):
            if color == 0:
                continue
            for kind, pts, radius in parts:
                if kind == "circle":
                    circles.append((pts[0], pts[1], radius))
                    circle_shapes.append((frame, rank, color))
                else:
                    polygons.append((frame, rank, color, len(pts)))
                    polygon_points.append(pts)
    meta = np.array([p[:3] for p in polygons] + circle_shapes, dtype=np.intc).reshape(-1, 3)
    return Shapes(*meta.T, counts=np.array([p[3] for p in polygons], dtype=np.intc),
                  points=np.concatenate(polygon_points).astype(np.float64, copy=False)
                  if polygons else np.zeros((0, 2)),
                  circles=np.array(circles, dtype=np.float64).reshape(-1, 3))


def _paint_frames(images, ranks_map, step: int, offset: int, shapes: Shapes,
                  update_ranks: bool = False) -> None:
    """Paint ``shapes`` into ``images[shape's frame]`` (F×R×R, changed in place) where no pixel of
    a higher rank lies in ``ranks_map``: the R×R ranks of what every frame already holds.
    ``update_ranks`` (one frame only): record what is painted in it. Compiled (``native.c``, the
    same arithmetic) where it could be built, else numpy."""
    if not len(shapes.frame):
        return
    if native.lib is None:
        _paint_with_numpy(images, ranks_map, step, offset, shapes, update_ranks)
        return
    if not (images.flags.c_contiguous and ranks_map.flags.c_contiguous):
        raise ValueError("the compiled painter paints C-contiguous frames and ranks only")
    ffi = native.ffi
    frame, rank, color, counts = (np.ascontiguousarray(a, dtype=np.intc) for a in
                                  (shapes.frame, shapes.rank, shapes.color, shapes.counts))
    points, circles = (np.ascontiguousarray(a, dtype=np.float64)
                       for a in (shapes.points, shapes.circles))
    native.lib.paint_frames(
        ffi.from_buffer("uint8_t[]", images), images.shape[-1],
        ffi.from_buffer("int16_t[]", ranks_map), step, offset, len(counts),
        ffi.from_buffer("int[]", counts), ffi.from_buffer("double[]", points), len(circles),
        ffi.from_buffer("double[]", circles), ffi.from_buffer("int[]", frame),
        ffi.from_buffer("int[]", rank), ffi.from_buffer("int[]", color), update_ranks)


def _paint_with_numpy(images, ranks_map, step, offset, shapes: Shapes, update_ranks) -> None:
    """``_paint_frames`` in numpy: the spans of every shape computed together."""
    n_polygons = len(shapes.counts)
    frame, rank = shapes.frame.tolist(), shapes.rank.tolist()
    colors = dict(zip(rank, shapes.color.tolist()))
    by_count: dict[int, list] = {}  # vertex count → [(frame, rank, vertices)]
    start = 0
    for i, count in enumerate(shapes.counts.tolist()):
        by_count.setdefault(count, []).append((frame[i], rank[i],
                                               shapes.points[start:start + count]))
        start += count
    spans = [_polygon_spans(group, step, offset) for group in by_count.values()]
    if len(shapes.circles):
        spans.append(_circle_spans([(frame[n_polygons + j], rank[n_polygons + j], (x, y), radius)
                                    for j, (x, y, radius) in enumerate(shapes.circles.tolist())],
                                   step, offset))
    _paint([np.concatenate(column) for column in zip(*spans)], colors, images, ranks_map,
           step, offset, update_ranks)


def _sampled_rows(first: np.ndarray, last: np.ndarray, step: int, offset: int):
    """(which shape, 256-px row) of every sampled row from ``first`` to ``last`` of each shape."""
    first = first + (offset - first) % step
    counts = np.maximum((last - first) // step + 1, 0)
    shape = np.repeat(np.arange(len(first)), counts)
    within = np.arange(len(shape)) - np.repeat(np.cumsum(counts) - counts, counts)
    return shape, first[shape] + step * within


def _polygon_spans(group, step: int, offset: int):
    """(frame, rank, row, start, stop) of each scan line: filled at pixel-centre height, ends
    rounded half-to-even."""
    frame = np.array([f for f, _, _ in group])
    rank = np.array([r for _, r, _ in group])
    pts = np.stack([p for _, _, p in group])
    y0 = np.maximum(np.ceil(pts[:, :, 1].min(axis=1) - 0.5), 0).astype(np.int64)
    y1 = np.minimum(np.floor(pts[:, :, 1].max(axis=1) - 0.5), SCENE_SIZE - 1).astype(np.int64)
    shape, rows = _sampled_rows(y0, y1, step, offset)
    yc = (rows + 0.5)[:, None]
    a, b = pts[shape], np.roll(pts, -1, axis=1)[shape]
    lo, hi = np.minimum(a[:, :, 1], b[:, :, 1]), np.maximum(a[:, :, 1], b[:, :, 1])
    dy = b[:, :, 1] - a[:, :, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (yc - a[:, :, 1]) / dy
    xs = a[:, :, 0] + t * (b[:, :, 0] - a[:, :, 0])
    crosses = (yc >= lo) & (yc <= hi) & (dy != 0)
    left = np.where(crosses, xs, np.inf).min(axis=1)
    right = np.where(crosses, xs, -np.inf).max(axis=1)
    ok = np.isfinite(left) & np.isfinite(right)
    return frame[shape[ok]], rank[shape[ok]], rows[ok], np.rint(left[ok]), np.rint(right[ok])


def _circle_spans(circles, step: int, offset: int):
    """(frame, rank, row, start, stop): pixels with (x − cx)² + (y − cy)² ≤ r² after shifting the
    centre by −0.5 px."""
    frame = np.array([f for f, _, _, _ in circles])
    rank = np.array([r for _, r, _, _ in circles])
    centres = np.array([c for _, _, c, _ in circles], dtype=np.float64) - 0.5
    radii = np.array([r for _, _, _, r in circles], dtype=np.float64)
    cx, cy = centres[:, 0], centres[:, 1]
    shape, rows = _sampled_rows(np.ceil(cy - radii).astype(np.int64),
                                np.floor(cy + radii).astype(np.int64), step, offset)
    half = np.sqrt(np.maximum(radii[shape] ** 2 - (rows - cy[shape]) ** 2, 0.0))
    return frame[shape], rank[shape], rows, np.ceil(cx[shape] - half), \
        np.floor(cx[shape] + half) + 1


def _paint(spans, colors: dict[int, int], images, ranks_map, step: int, offset: int,
           update_ranks: bool) -> None:
    frame, rank, rows, start, stop = spans
    keep = (rows >= 0) & (rows < SCENE_SIZE) & (stop > start)
    by_rank = np.argsort(rank[keep], kind="stable")
    frame, rank, rows, start, stop = (a[keep][by_rank] for a in (frame, rank, rows, start, stop))
    size = images.shape[-1]
    # The sampled columns offset + step·j inside [start, stop): j from ⌈(start − offset) / step⌉.
    first = np.clip(np.ceil((start - offset) / step), 0, size).astype(np.int64)
    end = np.clip(np.ceil((stop - offset) / step), 0, size).astype(np.int64)
    lengths = np.maximum(end - first, 0)
    starts = (frame * size + (rows - offset) // step) * size + first
    pixels = np.repeat(starts - np.cumsum(lengths) + lengths, lengths) + np.arange(lengths.sum())
    owners = np.repeat(rank, lengths)
    # Ranks in increasing order, each painted where nothing of a higher rank lies: the highest
    # rank covering a pixel wins. Within one rank (one object) every pixel has the same colour;
    # frames never share a pixel, so one pass paints them all. What this call paints needs no
    # rank map of its own: a later rank is always higher, so only what was there before (the
    # same for every frame) can hold a higher one.
    image, before, area = images.reshape(-1), ranks_map.reshape(-1), ranks_map.size
    single = len(images) == 1  # pixel indices are then the map's own
    bounds = np.flatnonzero(np.diff(owners)) + 1
    for segment in np.split(np.arange(len(pixels)), bounds) if len(pixels) else ():
        here, owner = pixels[segment], owners[segment[0]]
        here = here[before[here if single else here % area] < owner]
        image[here] = colors[int(owner)]
        if update_ranks:
            before[here] = owner


def downsample(frames: np.ndarray, resolution: int) -> np.ndarray:
    """(…, 256, 256) → (…, R, R), keeping the centre pixel of each block."""
    size = frames.shape[-1]
    if size == resolution:
        return frames
    if size % resolution:
        raise ValueError(f"cannot down-sample {size} px frames to {resolution}")
    step = size // resolution
    return np.ascontiguousarray(frames[..., step // 2::step, step // 2::step])


def upsample(frames: np.ndarray, size: int = SCENE_SIZE) -> np.ndarray:
    """(…, R, R) → (…, size, size) by pixel repetition."""
    factor = size // frames.shape[-1]
    if factor == 1:
        return frames
    return np.repeat(np.repeat(frames, factor, axis=-2), factor, axis=-1)


def to_rgb(frames: np.ndarray) -> np.ndarray:
    """Colour codes (…×H×W) → RGB uint8 (…×H×W×3), rows flipped so row 0 is the top (for people)."""
    return np.flip(np.array(COLOR_RGB, dtype=np.uint8)[np.asarray(frames)], axis=-3)


def save_png(frame: np.ndarray, path, scale: int = 2) -> None:
    from PIL import Image
    rgb = to_rgb(frame).repeat(scale, axis=0).repeat(scale, axis=1)
    Image.fromarray(rgb).save(path)


def save_gif(frames: np.ndarray, path, fps: int = 4, scale: int = 2) -> None:
    from PIL import Image
    rgb = to_rgb(frames).repeat(scale, axis=1).repeat(scale, axis=2)
    images = [Image.fromarray(f) for f in rgb]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


# A rollout as one picture (rollout_png): panels of PANEL px with GAP px between them, painted in
# GAP_CODE, a code no scene uses (PHYRE's palette has it as light red, for nothing in a task).
PANEL = SCENE_SIZE
GAP = 4
GAP_CODE = 7
GAP_RGB = (0xFC, 0xDF, 0xE3)


def panel_origin(row: int, column: int) -> tuple[int, int]:
    """(top, left) pixel of a rollout_png panel."""
    return row * (PANEL + GAP), column * (PANEL + GAP)


def rollout_png(context: np.ndarray, predicted: np.ndarray | None = None,
                truth: np.ndarray | None = None) -> bytes:
    """A PNG that any viewer shows as it is: the τ context frames and then the τ′ predicted ones
    left to right (row 0), and under the predictions the true frames, where given (row 1).
    Frames of any resolution are repeated up to 256 px; each panel is turned so its top row is the
    scene's top. The image has a palette: COLOR_RGB's seven colours and the gap's."""
    from io import BytesIO

    from PIL import Image
    context = upsample(np.asarray(context))
    later = [] if predicted is None else list(upsample(np.asarray(predicted)))
    rows = 1 if truth is None else 2
    columns = len(context) + max(len(later), 0 if truth is None else len(truth))
    top, left = panel_origin(rows, columns)
    canvas = np.full((top - GAP, left - GAP), GAP_CODE, np.uint8)
    for column, frame in enumerate(list(context) + later):
        y, x = panel_origin(0, column)
        canvas[y:y + PANEL, x:x + PANEL] = frame[::-1]
    if truth is not None:
        for offset, frame in enumerate(upsample(np.asarray(truth))):
            y, x = panel_origin(1, len(context) + offset)
            canvas[y:y + PANEL, x:x + PANEL] = frame[::-1]
    image = Image.fromarray(canvas, mode="P")
    image.putpalette([c for rgb in (*COLOR_RGB, GAP_RGB) for c in rgb])
    out = BytesIO()
    image.save(out, format="PNG", compress_level=1)  # mostly white scenes: fast and still small
    return out.getvalue()
