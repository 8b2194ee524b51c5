"""numpy ↔ phyre_msgs, in one place. Frames are uint8 colour codes; object states float32 T×N×14;
actions K×3 floats in [0, 1]. Frames also become sensor_msgs Images (rgb8), for viewers."""
from __future__ import annotations

import struct
import threading
from array import array

import numpy as np
import zstandard
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import String

from phyre_bench.render import to_rgb
from phyre_msgs.msg import Frames, ObjectStates
from phyre_msgs.srv import Score

from . import latent_blocks

FRAME_ENCODINGS = ("zstd", "raw", "")
# The most a Frames message may hold, decompressed: a batch of 100 rollouts of 17 frames (a whole
# run) at 256 px is 111 MB. A few kB of zstd can claim gigabytes (4,000 white frames are 8 kB),
# and would take them before anything could look at the frames.
MAX_FRAME_BYTES = 2 ** 27
# One (de)compressor per thread: they keep state between calls, and the search calls from a thread
# per stage.
_ZSTD = threading.local()


def _zstd() -> threading.local:
    if not hasattr(_ZSTD, "compressor"):
        # Level 1: frames are mostly white, so even the fastest level shrinks them about 400-fold;
        # moving the raw bytes through DDS and rclpy's conversions costs far more.
        _ZSTD.compressor = zstandard.ZstdCompressor(level=1)
        _ZSTD.decompressor = zstandard.ZstdDecompressor()
    return _ZSTD


def frames_to_msg(frames: np.ndarray, encoding: str = "zstd") -> Frames:
    """(…, H, W) uint8 → Frames with count = product of the leading dimensions."""
    frames = np.ascontiguousarray(frames, dtype=np.uint8)
    if frames.ndim < 2:
        raise ValueError("frames need at least 2 dimensions (H, W)")
    if encoding not in FRAME_ENCODINGS:
        raise ValueError(f"unknown frame encoding {encoding!r}")
    h, w = frames.shape[-2:]
    data = _zstd().compressor.compress(frames.data) if encoding == "zstd" else frames.tobytes()
    return Frames(count=int(frames.size // max(h * w, 1)), height=h, width=w, encoding=encoding,
                  data=data)


def rows_to_msg(frames: np.ndarray) -> tuple[Frames, list[int]]:
    """K×…×H×W frames → (a zstd Frames of them all, the compressed size of each of the K rows):
    each row is a Zstandard frame of its own, one after the other, which ``frames_from_msg``
    reads as one stream and ``row_msgs`` hands out row by row without decompressing them."""
    frames = np.ascontiguousarray(frames, dtype=np.uint8)
    if frames.ndim < 3:
        raise ValueError("rows of frames need at least 3 dimensions (K, H, W)")
    compressor = _zstd().compressor
    rows = [compressor.compress(row.data) for row in frames]
    h, w = frames.shape[-2:]
    return Frames(count=int(frames.size // max(h * w, 1)), height=h, width=w, encoding="zstd",
                  data=b"".join(rows)), [len(row) for row in rows]


def row_msgs(msg: Frames, row_bytes) -> list[Frames]:
    """A ``rows_to_msg`` message cut into its rows' own messages, given each row's compressed
    size: the same bytes, never decompressed."""
    rows = len(row_bytes)
    if msg.encoding != "zstd" or not rows or msg.count % rows or sum(row_bytes) != len(msg.data):
        raise ValueError(f"{len(msg.data)} bytes of {msg.encoding or 'raw'} frames do not split "
                         f"into {rows} zstd rows of {sum(row_bytes)} bytes")
    out, start = [], 0
    for size in row_bytes:
        out.append(Frames(count=msg.count // rows, height=msg.height, width=msg.width,
                          encoding="zstd", data=msg.data[start:start + size]))
        start += size
    return out


def _frame_bytes(msg: Frames) -> int:
    """The bytes ``msg``'s frames decode to, once its header is checked."""
    expected = msg.count * msg.height * msg.width
    if expected > MAX_FRAME_BYTES:
        raise ValueError(f"{msg.count}×{msg.height}×{msg.width} frames are more than the "
                         f"{MAX_FRAME_BYTES >> 20} MiB a message may carry: send smaller batches")
    if msg.encoding not in FRAME_ENCODINGS:
        raise ValueError(f"unknown frame encoding {msg.encoding!r}; expected one of "
                         f"{', '.join(e for e in FRAME_ENCODINGS if e)}")
    return expected


def _wrong_size(msg: Frames, size: int) -> ValueError:
    return ValueError(f"frames carry {size} bytes, expected {msg.count}×{msg.height}×"
                      f"{msg.width} = {msg.count * msg.height * msg.width}")


def frames_from_msg(msg: Frames, leading: tuple[int, ...] | None = None) -> np.ndarray:
    """Frames → count×H×W (or leading×H×W when ``leading`` multiplies to count)."""
    _frame_bytes(msg)  # a claimed size is refused before any memory is taken for it
    frames = frames_into(msg, np.empty((msg.count, msg.height, msg.width), np.uint8))
    if leading is not None:
        if int(np.prod(leading)) != msg.count:
            raise ValueError(f"{msg.count} frames do not split into {leading}")
        frames = frames.reshape(*leading, msg.height, msg.width)
    return frames


def frames_into(msg: Frames, out: np.ndarray) -> np.ndarray:
    """Frames decoded straight into ``out`` (K×…×H×W uint8 holding exactly the message's frames,
    each of its K rows contiguous: a slice of a larger array along its second axis, say), with
    no array of their own in between; → ``out``."""
    expected = _frame_bytes(msg)
    if out.size != expected or out.shape[-2:] != (msg.height, msg.width):
        raise ValueError(f"{msg.count} frames of {msg.height}×{msg.width} px do not fill an array "
                         f"of shape {out.shape}")
    if msg.encoding != "zstd":
        if len(msg.data) != expected:
            raise _wrong_size(msg, len(msg.data))
        out[...] = np.frombuffer(bytes(msg.data), np.uint8).reshape(out.shape)
        return out
    # across Zstandard frames: a message of rows_to_msg holds one per row
    reader = _zstd().decompressor.stream_reader(bytes(msg.data), read_across_frames=True)
    filled = 0
    try:
        for row in out:
            view = memoryview(row).cast("B")
            done = 0
            while done < len(view):
                got = reader.readinto(view[done:])
                if not got:
                    raise _wrong_size(msg, filled + done)
                done += got
            filled += done
        if reader.read(1):
            raise ValueError(f"frames carry more than the {msg.count}×{msg.height}×{msg.width} "
                             f"= {expected} bytes they claim")
    except zstandard.ZstdError as err:
        raise ValueError(f"frames are not valid zstd data: {err}") from None
    return out


def images_to_msgs(frames: np.ndarray, stamp, frame_id: str = "phyre_scene") -> list[Image]:
    """Colour-code frames (T×H×W) → one rgb8 Image per frame, row 0 at the top (for viewers)."""
    rgb = np.ascontiguousarray(to_rgb(frames))
    images = []
    for t in range(len(frames)):
        image = Image(height=frames.shape[1], width=frames.shape[2], encoding="rgb8",
                      is_bigendian=0, step=3 * frames.shape[2], data=rgb[t].tobytes())
        image.header.stamp, image.header.frame_id = stamp, frame_id
        images.append(image)
    return images


def rollout_view_msgs(png: bytes, label: str, task_id: str, stamp
                      ) -> tuple[CompressedImage, String]:
    """One rollout for viewers: its PNG (``render.rollout_png``: context, predicted and, where
    sampled, true frames) with the task as frame id, and a line of text that names it."""
    image = CompressedImage(format="png", data=png)
    image.header.stamp, image.header.frame_id = stamp, task_id
    return image, String(data=label)


def states_to_msg(states: np.ndarray) -> ObjectStates:
    states = np.ascontiguousarray(states, dtype=np.float32)
    if states.ndim != 3 or states.shape[2] != 14:
        raise ValueError(f"object states must be T×N×14, got {states.shape}")
    data = array("f")
    data.frombytes(memoryview(states).cast("B"))  # rclpy takes an array('f') in one step
    return ObjectStates(count=states.shape[0], objects=states.shape[1], data=data)


def states_from_msg(msg: ObjectStates) -> np.ndarray:
    data = np.frombuffer(msg.data, dtype=np.float32) if isinstance(msg.data, array) else \
        np.asarray(msg.data, dtype=np.float32)
    if data.size != msg.count * msg.objects * 14:
        raise ValueError("object states do not match their shape")
    return data.reshape(msg.count, msg.objects, 14)


def actions_to_msg(actions: np.ndarray) -> list[float]:
    """K×3 actions → the flat float list the services carry."""
    return np.asarray(actions, np.float32).ravel().tolist()


def actions_from_msg(values) -> np.ndarray:
    """A flat float array → K×3 actions; rejects empty, ragged, non-finite or out-of-range input."""
    a = np.asarray(values, dtype=np.float32)
    if a.size == 0:
        raise ValueError("the batch is empty")
    if a.size % 3:
        raise ValueError(f"actions must be K×3, got {a.size} numbers")
    a = a.reshape(-1, 3)
    if not np.isfinite(a).all():
        raise ValueError("actions contain NaN or infinity")
    if (a < 0).any() or (a > 1).any():
        raise ValueError("action components must be in [0, 1]")
    return a


def latents_to_msg(latents: np.ndarray | None) -> tuple[array, list]:
    """→ (flat float32 values, shape). An ``array('f')`` passes rclpy's type check in one step,
    where a list of floats is checked value by value."""
    if latents is None:
        return array("f"), []
    latents = np.ascontiguousarray(latents, dtype=np.float32)
    values = array("f")
    values.frombytes(memoryview(latents).cast("B"))  # one copy (tobytes() would make two)
    return values, list(latents.shape)


def latents_from_msg(values, shape) -> np.ndarray | None:
    if not len(shape):
        return None
    flat = np.frombuffer(values, dtype=np.float32) if isinstance(values, array) else \
        np.asarray(values, dtype=np.float32)
    if flat.size != int(np.prod(shape)):
        raise ValueError(f"{flat.size} latent values do not fill shape {tuple(shape)}")
    return flat.reshape(tuple(shape))


def set_latents(msg, latents: np.ndarray | None, shm_prefix: str = "") -> None:
    """Put a batch's latents in ``msg`` (a Rollout response): in a shared-memory block where the
    search that asked lives on this host (``shm_prefix``, the request's ``latents_shm_prefix``;
    ``latent_blocks``), in the message otherwise."""
    block = latent_blocks.write_block(shm_prefix, latents) if shm_prefix and latents is not None \
        else None
    if block is None:
        msg.latents, msg.latent_shape = latents_to_msg(latents)
        msg.latents_shm = ""
    else:
        msg.latents, msg.latent_shape, msg.latents_shm = array("f"), list(latents.shape), block


def latents_of(msg) -> np.ndarray | None:
    """The latents a Rollout response or Score request carries, in its values or its block
    (``latent_blocks.BlockError`` where the block is not here)."""
    latent_blocks.forget_removed()  # blocks of an evaluation that ended are unmapped here
    if msg.latents_shm:
        return latent_blocks.read_block(msg.latents_shm, msg.latent_shape)
    return latents_from_msg(msg.latents, msg.latent_shape)


def rollout_frames_to_msg(context: np.ndarray, predicted: np.ndarray | None,
                          encoding: str = "zstd") -> Frames:
    """K×τ×H×W context frames and K×τ′×H×W predicted ones → Frames of the K×(τ+τ′), each
    rollout's context then its prediction, as ``np.concatenate(axis=1)`` lays them out, without
    making that array (a batch's is tens of MB): compressed rollout by rollout into one stream.
    ``predicted`` None: the context alone."""
    if predicted is None:
        return frames_to_msg(context, encoding)
    context = np.ascontiguousarray(context, dtype=np.uint8)
    predicted = np.ascontiguousarray(predicted, dtype=np.uint8)
    if context.ndim != 4 or predicted.ndim != 4 or len(context) != len(predicted) or \
            context.shape[2:] != predicted.shape[2:]:
        raise ValueError(f"context {context.shape} and predicted {predicted.shape} frames are not "
                         f"K×T×H×W of the same K rollouts and frame size")
    if encoding not in FRAME_ENCODINGS:
        raise ValueError(f"unknown frame encoding {encoding!r}")
    # The size up front: it goes into the frame's header, so the reader decompresses straight
    # into a buffer of the right size instead of growing one.
    stream = _zstd().compressor.compressobj(size=context.nbytes + predicted.nbytes) \
        if encoding == "zstd" else None
    parts = []
    for own_context, own_prediction in zip(context, predicted):
        for block in (own_context, own_prediction):
            parts.append(stream.compress(block.data) if stream else block.tobytes())
    if stream:
        parts.append(stream.flush())
    h, w = context.shape[2:]
    return Frames(count=len(context) * (context.shape[1] + predicted.shape[1]), height=h, width=w,
                  encoding=encoding, data=b"".join(parts))


def score_request(context: np.ndarray | Frames, predicted: np.ndarray | Frames | None,
                  latents: np.ndarray | tuple | None, actions: np.ndarray, prefixes=()
                  ) -> Score.Request:
    """A ``Score`` request for K rollouts: their K×τ×H×W context frames and K×τ′×H×W predicted
    ones (None: the context alone, for a classifier that reads latents), their latents, the K×3
    actions and, for a τ′ sweep, the prefix lengths to score each rollout on.

    Frames and latents that came in a message may be passed on as they came, which spares
    decoding and encoding them again: ``context`` or ``predicted`` as the ``Frames`` message that
    carried them (predicted frames then travel in the request's own field), ``latents`` as a
    ``Rollout`` response's (values, shape, block name)."""
    values, shape, block = latents if isinstance(latents, tuple) else \
        (*latents_to_msg(latents), "")
    if isinstance(context, Frames) or isinstance(predicted, Frames):
        frames = context if isinstance(context, Frames) else frames_to_msg(context)
        passed = predicted if isinstance(predicted, Frames) else \
            Frames() if predicted is None else frames_to_msg(predicted)
    else:
        frames, passed = rollout_frames_to_msg(context, predicted), Frames()
    return Score.Request(rollouts=len(actions), frames=frames, predicted=passed, latents=values,
                         latent_shape=shape, latents_shm=block, actions=actions_to_msg(actions),
                         prefixes=list(prefixes))


def score_frames(request: Score.Request) -> np.ndarray:
    """A ``Score`` request's K×T×H×W frames, each rollout's context then its prediction, from the
    one stream of ``frames`` or, where ``predicted`` holds frames, from the two."""
    k = request.rollouts
    if request.frames.count % k:
        raise ValueError(f"{request.frames.count} frames do not split into {k} rollouts")
    if not request.predicted.count:
        return frames_from_msg(request.frames, (k, request.frames.count // k))
    if request.predicted.count % k:
        raise ValueError(f"{request.predicted.count} predicted frames do not split into {k} "
                         f"rollouts")
    size = (request.frames.height, request.frames.width)
    if (request.predicted.height, request.predicted.width) != size:
        raise ValueError(f"predicted frames of {request.predicted.height}×"
                         f"{request.predicted.width} px do not match the context's "
                         f"{size[0]}×{size[1]}")
    # Each message decoded into its columns of the one array: no concatenated copy of the
    # batch's frames (55 MB for 50 oracle rollouts at 256 px).
    tau = request.frames.count // k
    frames = np.empty((k, tau + request.predicted.count // k) + size, np.uint8)
    frames_into(request.frames, frames[:, :tau])
    frames_into(request.predicted, frames[:, tau:])
    return frames


# A RolloutRecord's CDR as rclpy's serialize_message lays it out (rmw_fastrtps, little-endian
# XCDR1): rclpy's conversion of a Python message costs 60-70 µs a record whatever it holds, more
# than anything else the search does per rollout. ``tests/test_msgs.py`` compares the two.
_CDR_HEADER = b"\x00\x01\x00\x00"
_NO_FRAMES = (struct.pack("<3I", 0, 0, 0), struct.pack("<I", 1) + b"\x00", struct.pack("<I", 0))
_EMPTY_SEQUENCE = struct.pack("<I", 0)
_PADDING = [bytes(n) for n in range(4)]


def _cdr_text(value: str) -> bytes:
    data = value.encode()
    return struct.pack("<I", len(data) + 1) + data + b"\x00"


def _cdr_frames(msg: Frames | None) -> tuple[bytes, ...]:
    if msg is None:
        return _NO_FRAMES
    data = msg.data if isinstance(msg.data, bytes) else bytes(msg.data)
    return (struct.pack("<3I", msg.count, msg.height, msg.width), _cdr_text(msg.encoding),
            struct.pack("<I", len(data)) + data)


def rollout_record_cdr(*, task_id: str, action: np.ndarray, model: str, model_version: str,
                       classifier: str, tau: int, tau_prime: int, context: Frames,
                       predicted: Frames | None, latents: np.ndarray | None, score: float,
                       gt_status: int, gt_frames: Frames | None, simulate_ms: float,
                       rollout_ms: float, score_ms: float, simulator_node: str,
                       forward_model_node: str, classifier_node: str) -> bytes:
    """The serialized phyre_msgs/RolloutRecord of these fields (None: an empty Frames, no
    latents), as ``serialize_message`` lays the message out: its fields in .msg order, each
    aligned to its size counted from after the header. Every piece below starts with a 4-byte
    field, but for gt_status, which follows the score in the same piece."""
    if latents is None:
        values = shape = _EMPTY_SEQUENCE
    else:
        flat = np.ascontiguousarray(latents, dtype="<f4")
        values = struct.pack("<I", flat.size) + flat.tobytes()
        shape = struct.pack(f"<{flat.ndim + 1}I", flat.ndim, *flat.shape)
    pieces = (_cdr_text(task_id), np.asarray(action, "<f4").reshape(3).tobytes(),
              _cdr_text(model), _cdr_text(model_version), _cdr_text(classifier),
              struct.pack("<2I", tau, tau_prime), *_cdr_frames(context), *_cdr_frames(predicted),
              values, shape, struct.pack("<fb", score, gt_status), *_cdr_frames(gt_frames),
              struct.pack("<3f", simulate_ms, rollout_ms, score_ms), _cdr_text(simulator_node),
              _cdr_text(forward_model_node), _cdr_text(classifier_node))
    out, size = [_CDR_HEADER], 0
    for piece in pieces:
        pad = -size % 4
        if pad:
            out.append(_PADDING[pad])
            size += pad
        out.append(piece)
        size += len(piece)
    return b"".join(out)
