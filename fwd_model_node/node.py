"""ROS 2 adapter of one forward model.

Services
  ~/rollout (phyre_msgs/srv/Rollout)  a batch of K rollouts of one task
  ~/load    (phyre_msgs/srv/Load)     swap the model or its weights in place ("NAME[:CHECKPOINT]")
Parameters
  model (str), checkpoint (str): what serves; setting them (together, in one call, to change both)
    loads that model in place, or is refused with the reason and the old model goes on serving
  tau (int: context frames the model needs, 0 = any),
  tau_prime (int: the longest horizon it serves), max_batch (int)
  batch_delay_s (float, default 0): answer each batch this much later, as a model on a remote
    accelerator would (its round trip and GPU time, no CPU): bench/scale_out.py and the replica
    tests use it to measure the distribution of batches on a machine with 2 cores
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from phyre_models import ModelSpec, RolloutBatch, make_forward_model
from phyre_models.interfaces import FOLLOWS_INPUT, check_frames
from phyre_msgs.srv import Rollout
from ros_glue import convert
from ros_glue.services import SwappableBackend, run_node, serve


class ForwardModelNode(Node):
    def __init__(self):
        super().__init__("fwd", start_parameter_services=False)  # SwappableBackend starts them
        self.declare_parameter("model", "oracle")
        self.declare_parameter("checkpoint", "")
        self.declare_parameter("tau", 0)
        self.declare_parameter("tau_prime", 20)
        self.declare_parameter("max_batch", 1000)
        self.declare_parameter("batch_delay_s", 0.0)
        self.model = SwappableBackend(self, make_forward_model, ModelSpec, "model", "forward model")
        # A group of its own, reentrant: up to BATCHES_AT_ONCE batches at a time, each wholly on
        # the model that served as it started, while a load builds the next model beside them
        # (SwappableBackend.use says why).
        serve(self, Rollout, "~/rollout", self.on_rollout, callback_group=ReentrantCallbackGroup())
        model = self.model.backend
        if getattr(model, "reads_task", False):
            _tasks()  # loaded now rather than in the first batch
        self.get_logger().info(f"forward model {model.name} ({model.version}) ready")

    def _batch(self, request, model) -> RolloutBatch:
        """The request as a batch for ``model``; the task's scene only for a model that reads it
        (the oracle): every other model needs only what the message carries."""
        task = _task(request.task_id) if getattr(model, "reads_task", False) else None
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
        check_frames(context, getattr(model, "frame_size", FOLLOWS_INPUT))
        frames_for = np.array(request.frames_for, np.int64) if request.only_frames_for else None
        if len(request.states) not in (0, len(actions)):
            raise ValueError(f"{len(request.states)} object-state entries for {len(actions)} "
                             f"actions")
        # Only an object model reads them; the search sends them while its answers say it does.
        states = np.stack([convert.states_from_msg(s) for s in request.states]) \
            if len(request.states) and getattr(model, "reads_states", False) else None
        return RolloutBatch(task, actions, context, request.tau_prime, frames_for, states)

    def on_rollout(self, request, response):
        try:
            with self.model.use() as model:
                response.reads_states = bool(getattr(model, "reads_states", False))
                result = model.rollout(self._batch(request, model))
        except (ValueError, KeyError, RuntimeError) as err:  # RuntimeError: torch refused the input
            response.success, response.message = False, str(err)
            return response
        delay = self.get_parameter("batch_delay_s").value
        if delay > 0:
            time.sleep(delay)  # the emulated accelerator's time: this batch's slot stays taken
        response.success = True
        response.model, response.model_version = model.name, model.version
        response.predicted = convert.frames_to_msg(result.frames)
        convert.set_latents(response, result.latents, request.latents_shm_prefix)
        return response


def _tasks() -> dict:
    """The task set, loaded on first use: only the oracle's server needs it."""
    from phyre_bench.taskset import load_tasks
    return load_tasks()


def _task(task_id: str):
    tasks = _tasks()
    if task_id not in tasks:
        raise ValueError(f"unknown task {task_id!r}")
    return tasks[task_id]


def main(args=None):
    run_node(ForwardModelNode, args)


if __name__ == "__main__":
    main()
