"""ROS 2 adapter of one classifier.

Services
  ~/score (phyre_msgs/srv/Score)  K rollouts → K scores (or P×K: each on P prefixes)
  ~/load  (phyre_msgs/srv/Load)   swap the classifier in place
Parameters
  classifier (str), checkpoint (str), max_batch (int)
"""
from __future__ import annotations

import threading

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node

from phyre_msgs.srv import Load, Score
from phyre_ros import convert
from phyre_ros.ros import run_node

from .base import make_classifier, score_prefixes


class ClassifierNode(Node):
    def __init__(self):
        super().__init__("classifier")
        self.declare_parameter("classifier", "touch")
        self.declare_parameter("checkpoint", "")
        self.declare_parameter("max_batch", 1000)
        spec = self.get_parameter("classifier").value
        if self.get_parameter("checkpoint").value:
            spec += ":" + self.get_parameter("checkpoint").value
        self.classifier = make_classifier(spec)
        self._lock = threading.Lock()
        self.create_service(Score, "~/score", self.on_score,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(Load, "~/load", self.on_load,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"classifier {self.classifier.name} ready")

    def on_score(self, request, response):
        try:
            k = request.rollouts
            if k == 0 or request.frames.count == 0:
                raise ValueError("the batch is empty")
            if k > self.get_parameter("max_batch").value:
                raise ValueError(f"batch of {k} is larger than max_batch")
            if request.frames.count % k:
                raise ValueError(f"{request.frames.count} frames do not split into {k} rollouts")
            frames = convert.frames_from_msg(request.frames, (k, request.frames.count // k))
            latents = convert.latents_from_msg(request.latents, request.latent_shape)
            actions = convert.actions_from_msg(request.actions) if len(request.actions) else None
            if actions is not None and len(actions) != k:
                raise ValueError(f"{len(actions)} actions for {k} rollouts")
            lengths = list(request.prefixes) or [frames.shape[1]]
            if not all(1 <= n <= frames.shape[1] for n in lengths):
                raise ValueError(f"prefixes {lengths} must lie in 1..{frames.shape[1]} frames")
            with self._lock:
                classifier = self.classifier
                scores = score_prefixes(classifier, frames, latents, actions, lengths)
        except (ValueError, RuntimeError) as err:  # RuntimeError: torch refused the input
            response.success, response.message = False, str(err)
            return response
        response.success, response.classifier = True, classifier.name
        response.scores = np.asarray(scores, np.float32).ravel().tolist()
        return response

    def on_load(self, request, response):
        try:
            classifier = make_classifier(request.spec)
        except (ValueError, OSError) as err:
            response.success, response.message = False, str(err)
            return response
        with self._lock:
            self.classifier = classifier
        response.success, response.name, response.version = True, classifier.name, \
            classifier.version
        return response


def main(args=None):
    run_node(ClassifierNode, args)


if __name__ == "__main__":
    main()
