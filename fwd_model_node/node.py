"""ROS 2 adapter of one forward model.

Services
  ~/rollout (phyre_msgs/srv/Rollout)  a batch of K rollouts of one task
  ~/load    (phyre_msgs/srv/Load)     swap the model or its weights in place ("NAME[:CHECKPOINT]")
Parameters
  model (str), checkpoint (str), tau (int: context frames the model needs, 0 = any),
  tau_prime (int: the longest horizon it serves), max_batch (int)
"""
from __future__ import annotations

import threading

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node

from phyre_msgs.srv import Load, Rollout
from phyre_ros import convert
from phyre_ros.ros import run_node
from phyre_sim_node.taskset import load_tasks

from .base import RolloutBatch, make_model


class ForwardModelNode(Node):
    def __init__(self):
        super().__init__("fwd")
        self.declare_parameter("model", "oracle")
        self.declare_parameter("checkpoint", "")
        self.declare_parameter("tau", 0)
        self.declare_parameter("tau_prime", 20)
        self.declare_parameter("max_batch", 1000)
        self.tasks = load_tasks()
        self._lock = threading.Lock()
        spec = self.get_parameter("model").value
        if self.get_parameter("checkpoint").value:
            spec += ":" + self.get_parameter("checkpoint").value
        self.model = make_model(spec)
        # One group each: a rollout and a load never run at the same time (the lock also guards).
        self.create_service(Rollout, "~/rollout", self.on_rollout,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(Load, "~/load", self.on_load,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"forward model {self.model.name} ({self.model.version}) ready")

    def _batch(self, request) -> RolloutBatch:
        if request.task_id not in self.tasks:
            raise ValueError(f"unknown task {request.task_id!r}")
        actions = convert.actions_from_msg(request.actions)
        if len(actions) > self.get_parameter("max_batch").value:
            raise ValueError(f"batch of {len(actions)} is larger than max_batch")
        if request.context.count % len(actions):
            raise ValueError(f"{request.context.count} context frames for {len(actions)} actions")
        tau = request.context.count // len(actions)
        expected = self.get_parameter("tau").value
        if expected and tau != expected:
            raise ValueError(f"this model needs tau={expected} context frames, got {tau}")
        if request.tau_prime > self.get_parameter("tau_prime").value:
            raise ValueError(f"tau_prime {request.tau_prime} is above this node's limit "
                             f"{self.get_parameter('tau_prime').value}")
        context = convert.frames_from_msg(request.context, (len(actions), tau))
        return RolloutBatch(self.tasks[request.task_id], actions, context, request.tau_prime)

    def on_rollout(self, request, response):
        try:
            batch = self._batch(request)
            with self._lock:
                model = self.model
                result = model.rollout(batch)
        except (ValueError, KeyError, RuntimeError) as err:  # RuntimeError: torch refused the input
            response.success, response.message = False, str(err)
            return response
        response.success = True
        response.model, response.model_version = model.name, model.version
        response.predicted = convert.frames_to_msg(result.frames)
        response.latents, response.latent_shape = convert.latents_to_msg(result.latents)
        return response

    def on_load(self, request, response):
        try:
            model = make_model(request.spec)
        except (ValueError, OSError) as err:
            response.success, response.message = False, str(err)
            return response
        with self._lock:
            self.model = model
        response.success, response.name, response.version = True, model.name, model.version
        self.get_logger().info(f"loaded {model.name} ({model.version})")
        return response


def main(args=None):
    run_node(ForwardModelNode, args)


if __name__ == "__main__":
    main()
