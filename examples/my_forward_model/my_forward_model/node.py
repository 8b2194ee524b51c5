"""A third-party forward model for the phyre-ros graph: "constant velocity".

The model: every object that moved between the last two context seconds (its position in the
request's object states) keeps moving at that velocity, in a straight line, with no gravity,
rotation or collisions. Its pixels in the last context frame (those of its colour within its reach
of its centre of mass) are moved by that displacement times t for predicted second t; the spot it
leaves becomes white, and everything else stays as in the last context frame. With one context
frame, or without object states, nothing moves: it repeats the last context frame.

It imports only rclpy, numpy and phyre_msgs, so it decodes and encodes the messages itself:
  context frames  Frames "raw" (or ""): count x height x width uint8 colour codes, C order. The
                  search node sends zstd unless its `context_encoding` parameter is "raw"; a zstd
                  context is refused with a one-line reason saying so (zstd is not in the standard
                  library of Python 3.11).
  states          K ObjectStates: tau x N x 14 float32 per action (x/256, y/256, angle/2pi,
                  diameter/256, one-hot shape, one-hot colour), the red ball last; the search
                  sends them while the answers say reads_states.
  predictions     Frames "raw": K (or len(frames_for)) x tau_prime x H x W, at the context's size.

Service    ~/rollout (phyre_msgs/srv/Rollout)
Parameters tau_prime (int, 20: the longest horizon served), max_batch (int, 1000)
Start      python -m my_forward_model.node --ros-args -r __node:=my_fwd
"""
from __future__ import annotations

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from phyre_msgs.msg import Frames
from phyre_msgs.srv import Rollout

MODEL = "constant_velocity"
VERSION = "0.1.0"
WHITE, BLACK = 0, 6  # colour codes 0 white, 1 red, 2 green, 3 blue, 4 purple, 5 gray, 6 black
BALL, BAR, JAR, STICKS = range(4)  # state columns 4..7, one-hot shape
STILL = 0.25  # px per second: an object moving less than this counts as still


def parse_actions(values) -> int:
    """The number of actions K in a flat K x 3 float list; raises ValueError with the reason."""
    a = np.asarray(values, dtype=np.float32)
    if a.size == 0:
        raise ValueError("the batch is empty")
    if a.size % 3:
        raise ValueError(f"actions must be K x 3, got {a.size} numbers")
    if not np.isfinite(a).all():
        raise ValueError("actions contain NaN or infinity")
    if (a < 0).any() or (a > 1).any():
        raise ValueError("action components must be in [0, 1]")
    return a.size // 3


def decode_frames(msg: Frames, rollouts: int) -> np.ndarray:
    """A raw Frames message -> rollouts x tau x H x W uint8."""
    if msg.encoding not in ("raw", ""):
        raise ValueError(f"context frames are {msg.encoding!r}-encoded; {MODEL} reads raw frames "
                         f"only: set the search node's context_encoding parameter to raw")
    expected = msg.count * msg.height * msg.width
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if data.size != expected:
        raise ValueError(f"context frames carry {data.size} bytes, expected {msg.count} x "
                         f"{msg.height} x {msg.width} = {expected}")
    if msg.count == 0 or msg.count % rollouts:
        raise ValueError(f"{msg.count} context frames for {rollouts} actions")
    if msg.height != msg.width or msg.height == 0:
        raise ValueError(f"context frames must be square, got {msg.height} x {msg.width}")
    return data.reshape(rollouts, msg.count // rollouts, msg.height, msg.width)


def decode_states(msgs, rollouts: int, tau: int) -> list[np.ndarray] | None:
    """K ObjectStates messages -> K arrays tau x N x 14 (None when the request has none)."""
    if len(msgs) == 0:
        return None
    if len(msgs) != rollouts:
        raise ValueError(f"{len(msgs)} object-state entries for {rollouts} actions")
    states = []
    for msg in msgs:
        data = np.frombuffer(msg.data, dtype=np.float32) if hasattr(msg.data, "typecode") \
            else np.asarray(msg.data, dtype=np.float32)
        if data.size != msg.count * msg.objects * 14:
            raise ValueError("object states do not match their shape")
        if msg.count != tau:
            raise ValueError(f"object states cover {msg.count} seconds, the context {tau}")
        states.append(data.reshape(msg.count, msg.objects, 14))
    return states


def encode_frames(frames: np.ndarray) -> Frames:
    """(..., H, W) uint8 -> a raw Frames message (the graph's nodes read raw as well as zstd)."""
    frames = np.ascontiguousarray(frames, dtype=np.uint8)
    h, w = frames.shape[-2:]
    return Frames(count=int(frames.size // (h * w)), height=h, width=w, encoding="raw",
                  data=frames.tobytes())


def predict(context: np.ndarray, states: np.ndarray | None, tau_prime: int) -> np.ndarray:
    """One rollout: tau x S x S context frames and tau x N x 14 states -> tau_prime x S x S."""
    last = context[-1]
    size = last.shape[-1]
    out = np.repeat(last[None], tau_prime, axis=0)
    if states is None or len(states) < 2 or tau_prime == 0 or states.shape[1] == 0:
        return out
    centre = states[-1, :, :2] * size  # x, y in px at this size; row 0 is the floor (y up)
    velocity = (states[-1, :, :2] - states[-2, :, :2]) * size  # px per second (1 fps)
    colour = np.argmax(states[-1, :, 8:14], axis=1) + 1
    shape = np.argmax(states[-1, :, 4:8], axis=1)
    diameter = states[-1, :, 3] * size
    # A jar's or sticks' centre of mass is off its middle: search the whole diameter around it.
    reach = np.where(np.isin(shape, (JAR, STICKS)), diameter, diameter / 2) + 1
    moving = (np.hypot(*velocity.T) >= STILL) & (colour != BLACK)
    if not moving.any():
        return out
    rows, cols = np.indices(last.shape)
    y, x = rows + 0.5, cols + 0.5  # pixel centres
    pixels = []
    background = last.copy()
    for i in np.flatnonzero(moving):
        mask = (last == colour[i]) & ((x - centre[i, 0]) ** 2 + (y - centre[i, 1]) ** 2
                                      <= reach[i] ** 2)
        background[mask] = WHITE
        pixels.append((i, *np.nonzero(mask)))
    for t in range(tau_prime):
        frame = out[t]
        frame[:] = background
        for i, r, c in pixels:  # in state order: the red ball, last, is drawn on top
            dc, dr = np.rint(velocity[i] * (t + 1)).astype(np.int64)
            r2, c2 = r + dr, c + dc
            keep = (r2 >= 0) & (r2 < size) & (c2 >= 0) & (c2 < size)
            frame[r2[keep], c2[keep]] = colour[i]
    return out


class ConstantVelocityNode(Node):
    def __init__(self):
        super().__init__("my_fwd")
        self.declare_parameter("tau_prime", 20)
        self.declare_parameter("max_batch", 1000)
        self.create_service(Rollout, "~/rollout", self.on_rollout)
        self.get_logger().info(f"forward model {MODEL} ({VERSION}) ready")

    def on_rollout(self, request, response):
        try:
            response.predicted = encode_frames(self._predict(request))
        except ValueError as err:
            response.success, response.message = False, str(err)
            return response
        response.success = True
        response.model, response.model_version = MODEL, VERSION
        response.reads_states = True  # else the search sends the next batches without them
        # no latents: response.latents and response.latent_shape stay empty
        return response

    def _predict(self, request) -> np.ndarray:
        k = parse_actions(request.actions)
        if k > self.get_parameter("max_batch").value:
            raise ValueError(f"batch of {k} is larger than max_batch")
        limit = self.get_parameter("tau_prime").value
        if request.tau_prime > limit:
            raise ValueError(f"tau_prime {request.tau_prime} is above this node's limit {limit}")
        context = decode_frames(request.context, k)
        states = decode_states(request.states, k, context.shape[1])
        rows = range(k)
        if request.only_frames_for:
            rows = [int(i) for i in request.frames_for]
            if any(i >= k for i in rows):
                raise ValueError(f"frames_for names a rollout beyond the batch of {k}")
        size = context.shape[-1]
        out = np.empty((len(rows), request.tau_prime, size, size), np.uint8)
        for j, i in enumerate(rows):
            out[j] = predict(context[i], None if states is None else states[i], request.tau_prime)
        return out


def main(args=None):
    rclpy.init(args=args)
    node = ConstantVelocityNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
