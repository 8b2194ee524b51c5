"""ROS 2 adapter of the simulator: the batched ``simulate`` service, and topics to watch what it
simulates.

Services
  ~/simulate (phyre_msgs/srv/Simulate)  a batch of actions on one task, in the node's process or on
                                        a pool (``workers``); streams one rollout per task (below)
  ~/play     (phyre_msgs/srv/Simulate)  simulate the first action and publish its frames one by one
Topics
  ~/image   (sensor_msgs/Image, rgb8, row 0 at the top: for standard viewers)
  ~/frames  (phyre_msgs/Frames)
  ~/objects (phyre_msgs/ObjectStates)
  While it serves ``~/simulate``, the node streams one rollout of every ``stream_every``-th task it
  simulates: the first action (if valid) of the first call on that task that asks for frames,
  exactly as simulated for that call (its frames, resolution and length: context frames for the
  search), as one Frames and one ObjectStates message holding the whole rollout and, while anyone
  subscribes to ``~/image``, one Image per frame. Published from a callback of its own once the
  response is built; the object states come from the same run (recorded for that action only).
  ``~/play`` publishes one frame per message on all three, at ``play_rate_hz``.
Parameters
  workers (int, 0 = all cores, 1 = in the node's own process), max_batch (int), play_rate_hz (float),
  stream_every (int, default 1: every task; 0: stream nothing)
"""
from __future__ import annotations

import threading

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

from phyre_bench.batch import make_pool, simulate_many
from phyre_bench.constants import INVALID, MAX_FRAMES, SCENE_SIZE
from phyre_bench.taskset import load_tasks
from phyre_msgs.msg import Frames, ObjectStates
from phyre_msgs.srv import Simulate
from ros_glue import convert
from ros_glue.services import run_node, serve

from .streaming import StreamPicker


class SimNode(Node):
    def __init__(self):
        super().__init__("sim")
        self.declare_parameter("workers", 0)
        self.declare_parameter("max_batch", 1000)
        self.declare_parameter("play_rate_hz", 4.0)
        self.declare_parameter("stream_every", 1)
        workers = self.get_parameter("workers").value or None
        self.pool = None if workers == 1 else make_pool(workers)
        load_tasks()  # which every request is checked against: now, not in the first one
        group = ReentrantCallbackGroup()
        serve(self, Simulate, "~/simulate", self.on_simulate,
                  callback_group=group)
        serve(self, Simulate, "~/play", self.on_play, callback_group=group)
        qos = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
        self.image_pub = self.create_publisher(Image, "~/image", qos)
        self.frames_pub = self.create_publisher(Frames, "~/frames", qos)
        self.objects_pub = self.create_publisher(ObjectStates, "~/objects", qos)
        self._playing: list = []
        self._play_timer = None
        self._picker = StreamPicker()
        # The rollout to stream next (frames, object states); a newer one replaces it unpublished.
        self._to_stream = None
        self._to_stream_lock = threading.Lock()
        # Publishing runs in a callback of its own, so a simulate response never waits for it.
        self._stream_trigger = self.create_guard_condition(
            self._publish_streamed, callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info("simulator ready")

    def _checked_actions(self, request):
        actions = convert.actions_from_msg(request.actions)
        if len(actions) > self.get_parameter("max_batch").value:
            raise ValueError(f"batch of {len(actions)} actions is larger than max_batch "
                             f"{self.get_parameter('max_batch').value}")
        if request.frames > MAX_FRAMES:
            raise ValueError(f"at most {MAX_FRAMES} frames per action (1 fps over 1000 steps)")
        side = request.resolution or SCENE_SIZE
        if len(actions) * max(request.frames, 1) * side * side > convert.MAX_FRAME_BYTES:
            raise ValueError(f"{len(actions)} actions × {request.frames} frames at {side} px are "
                             f"more than the {convert.MAX_FRAME_BYTES >> 20} MiB of frames a "
                             f"response may carry: send smaller batches")
        if request.task_id not in load_tasks():  # before a stream picks the task
            raise KeyError(f"unknown task {request.task_id!r}")
        return actions

    def _serve(self, request, response, stream: bool):
        """Simulate the request into ``response``; ``stream``: also hand its first rollout, with
        that run's object states, to the stream."""
        claimed = False
        try:
            actions = self._checked_actions(request)
            claimed = stream and self._picker.claim(
                request.task_id, self.get_parameter("stream_every").value, request.frames > 0)
            statuses, frames, features = simulate_many(
                request.task_id, actions, request.frames, request.need_features, pool=self.pool,
                frames_only=request.frames_only, resolution=request.resolution or SCENE_SIZE,
                features_of=(0,) if claimed else ())
        except (ValueError, KeyError) as err:  # e.g. a resolution that does not divide 256
            if claimed:
                self._picker.give_back(request.task_id)
            response.success, response.message = False, str(err.args[0] if err.args else err)
            return response
        response.success = True
        response.statuses = statuses.tolist()
        # one Zstandard frame per action: the search logs each action's as it came
        response.frames, response.frame_bytes = convert.rows_to_msg(frames)
        if request.need_features:
            response.features = [convert.states_to_msg(f) if f is not None else ObjectStates()
                                 for f in features]
        if claimed and statuses[0] == INVALID:  # nothing to show: a later call of the task streams
            self._picker.give_back(request.task_id)
        elif claimed:
            with self._to_stream_lock:
                self._to_stream = (frames[0].copy(), features[0])  # not the whole batch's frames
            self._stream_trigger.trigger()
        return response

    def on_simulate(self, request, response):
        return self._serve(request, response, stream=True)

    def on_play(self, request, response):
        request.frames = request.frames or MAX_FRAMES
        request.need_features = True
        request.actions = list(request.actions[:3])
        response = self._serve(request, response, stream=False)
        if response.success and response.statuses[0] != INVALID:
            frames = convert.frames_from_msg(response.frames)
            states = convert.states_from_msg(response.features[0])
            self._playing = [(frames[t], states[min(t, len(states) - 1)]) for t in range(len(frames))]
            if self._play_timer is None:
                self._play_timer = self.create_timer(
                    1.0 / self.get_parameter("play_rate_hz").value, self._publish_next)
        elif response.success:
            response.message = "the action is invalid: nothing to play"
        return response

    def _publish_next(self):
        if not self._playing:
            return
        frame, states = self._playing.pop(0)
        self.image_pub.publish(convert.images_to_msgs(frame[None], self.get_clock().now().to_msg())[0])
        self.frames_pub.publish(convert.frames_to_msg(frame[None]))
        self.objects_pub.publish(convert.states_to_msg(states[None]))

    def _publish_streamed(self):
        with self._to_stream_lock:
            rollout, self._to_stream = self._to_stream, None
        if rollout is None:  # a trigger whose rollout an earlier callback already published
            return
        frames, states = rollout
        self.frames_pub.publish(convert.frames_to_msg(frames))
        self.objects_pub.publish(convert.states_to_msg(states))
        # Drawn only while a viewer listens: RGB images are most of a streamed rollout's cost
        # (3 × 196 KB drawn and sent at 256 px; its frames and states are a few hundred bytes).
        if self.image_pub.get_subscription_count():
            for image in convert.images_to_msgs(frames, self.get_clock().now().to_msg()):
                self.image_pub.publish(image)

    def destroy_node(self):
        if self.pool is not None:
            self.pool.terminate()
        super().destroy_node()


def main(args=None):
    run_node(SimNode, args)


if __name__ == "__main__":
    main()
