"""ROS 2 adapter of one classifier.

Services
  ~/score (phyre_msgs/srv/Score)  K rollouts → K scores (or P×K: each on P prefixes)
  ~/load  (phyre_msgs/srv/Load)   swap the classifier in place
Parameters
  classifier (str), checkpoint (str): what serves; setting them (together, in one call, to change
    both) loads that classifier in place, or is refused with the reason and the old one goes on
  max_batch (int)
"""
from __future__ import annotations

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from phyre_models import ModelSpec, make_classifier
from phyre_models.interfaces import FOLLOWS_INPUT, check_frameless_request, check_frames
from phyre_msgs.srv import Score
from ros_glue import convert
from ros_glue.services import SwappableBackend, run_node, serve


class ClassifierNode(Node):
    def __init__(self):
        super().__init__("classifier", start_parameter_services=False)  # SwappableBackend starts them
        self.declare_parameter("classifier", "touch")
        self.declare_parameter("checkpoint", "")
        self.declare_parameter("max_batch", 1000)
        self.classifier = SwappableBackend(self, make_classifier, ModelSpec, "classifier",
                                           "classifier")
        # Reentrant: up to BATCHES_AT_ONCE batches at a time (SwappableBackend.use says why).
        serve(self, Score, "~/score", self.on_score, callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f"classifier {self.classifier.backend.name} ready")

    def on_score(self, request, response):
        try:
            # Taken first: the classifier serving as the batch arrives scores all of it.
            with self.classifier.use() as classifier:
                scores = self._score(request, classifier)
        except (ValueError, RuntimeError) as err:  # RuntimeError: torch refused the input
            response.success, response.message = False, str(err)
            return response
        response.success, response.classifier = True, classifier.name
        response.scores = np.asarray(scores, np.float32).ravel().tolist()
        return response

    def _score(self, request, classifier) -> np.ndarray:
        k = request.rollouts
        if k == 0 or request.frames.count == 0:
            raise ValueError("the batch is empty")
        if k > self.get_parameter("max_batch").value:
            raise ValueError(f"batch of {k} is larger than max_batch")
        frames = convert.score_frames(request)
        latents = convert.latents_of(request)
        actions = convert.actions_from_msg(request.actions) if len(request.actions) else None
        if actions is not None and len(actions) != k:
            raise ValueError(f"{len(actions)} actions for {k} rollouts")
        lengths = list(request.prefixes) or [frames.shape[1]]
        if not all(n >= 1 for n in lengths):
            raise ValueError(f"prefixes {lengths} must be at least 1 frame long")
        check_frames(frames, getattr(classifier, "frame_size", FOLLOWS_INPUT))
        check_frameless_request(classifier, frames.shape[1], latents, lengths)
        return classifier.score_prefixes(frames, latents, actions, lengths)


def main(args=None):
    run_node(ClassifierNode, args)


if __name__ == "__main__":
    main()
