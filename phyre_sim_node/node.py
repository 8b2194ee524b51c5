"""ROS 2 adapter of the simulator: the batched ``simulate`` service, and topics to watch a rollout.

Services
  ~/simulate (phyre_msgs/srv/Simulate)  a batch of actions on one task, on a pool of all cores
  ~/play     (phyre_msgs/srv/Simulate)  simulate the first action and publish its frames
Topics (published when a task is played)
  ~/image   (sensor_msgs/Image, rgb8, row 0 at the top: for standard viewers)
  ~/frames  (phyre_msgs/Frames, one colour-code frame per message)
  ~/objects (phyre_msgs/ObjectStates, one time step per message)
Parameters
  workers (int, 0 = all cores, 1 = in the node's own process), max_batch (int), play_rate_hz (float)
"""
from __future__ import annotations

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

from phyre_bench.batch import make_pool, simulate_many
from phyre_bench.constants import FPS, MAX_STEPS, SCENE_SIZE
from phyre_bench.render import to_rgb
from phyre_msgs.msg import Frames, ObjectStates
from phyre_msgs.srv import Simulate
from ros_glue import convert
from ros_glue.services import run_node

MAX_FRAMES = MAX_STEPS // FPS + 1  # 17 frames at 1 fps cover a whole run


class SimNode(Node):
    def __init__(self):
        super().__init__("sim")
        self.declare_parameter("workers", 0)
        self.declare_parameter("max_batch", 1000)
        self.declare_parameter("play_rate_hz", 4.0)
        workers = self.get_parameter("workers").value or None
        self.pool = None if workers == 1 else make_pool(workers)
        group = ReentrantCallbackGroup()
        self.create_service(Simulate, "~/simulate", self.on_simulate, callback_group=group)
        self.create_service(Simulate, "~/play", self.on_play, callback_group=group)
        qos = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
        self.image_pub = self.create_publisher(Image, "~/image", qos)
        self.frames_pub = self.create_publisher(Frames, "~/frames", qos)
        self.objects_pub = self.create_publisher(ObjectStates, "~/objects", qos)
        self._playing: list = []
        self._play_timer = None
        self.get_logger().info("simulator ready")

    def _run(self, request):
        actions = convert.actions_from_msg(request.actions)
        if len(actions) > self.get_parameter("max_batch").value:
            raise ValueError(f"batch of {len(actions)} actions is larger than max_batch "
                             f"{self.get_parameter('max_batch').value}")
        if request.frames > MAX_FRAMES:
            raise ValueError(f"at most {MAX_FRAMES} frames per action (1 fps over 1000 steps)")
        return simulate_many(request.task_id, actions, request.frames, request.need_features,
                             pool=self.pool, frames_only=request.frames_only,
                             resolution=request.resolution or SCENE_SIZE)

    def on_simulate(self, request, response):
        try:
            statuses, frames, features = self._run(request)
        except (ValueError, KeyError) as err:
            response.success, response.message = False, str(err.args[0] if err.args else err)
            return response
        response.success = True
        response.statuses = statuses.tolist()
        response.frames = convert.frames_to_msg(frames)
        if features is not None:
            response.features = [convert.states_to_msg(f) if f is not None else ObjectStates()
                                 for f in features]
        return response

    def on_play(self, request, response):
        request.frames = request.frames or MAX_FRAMES
        request.need_features = True
        request.actions = list(request.actions[:3])
        response = self.on_simulate(request, response)
        if response.success and response.statuses[0] != 0:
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
        stamp = self.get_clock().now().to_msg()
        image = Image(height=frame.shape[0], width=frame.shape[1], encoding="rgb8",
                      is_bigendian=0, step=3 * frame.shape[1])
        image.header.stamp, image.header.frame_id = stamp, "phyre_scene"
        image.data = np.ascontiguousarray(to_rgb(frame)).tobytes()
        self.image_pub.publish(image)
        self.frames_pub.publish(convert.frames_to_msg(frame[None]))
        self.objects_pub.publish(convert.states_to_msg(states[None]))

    def destroy_node(self):
        if self.pool is not None:
            self.pool.terminate()
        super().destroy_node()


def main(args=None):
    run_node(SimNode, args)


if __name__ == "__main__":
    main()
