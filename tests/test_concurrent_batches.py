"""A model node serves two batches at once (``ros_glue.services.BATCHES_AT_ONCE``: the search keeps
two calls of a stage in flight, and the second runs on the core the rest of the graph leaves idle).
A real forward-model node and a real classifier node run in a process of their own, each node spun
as ``run_node`` spins it, with a backend that answers only once two batches are inside it at the
same time: a node serving one batch at a time fails both calls."""
import subprocess
import sys

import pytest

from phyre_ros.graph import private_domain
from phyre_ros.launch import ros_environment

pytestmark = pytest.mark.slow  # real nodes

PROBE = """
import sys, threading
import numpy as np
import rclpy
from rclpy.executors import MultiThreadedExecutor
from classifier_node.node import ClassifierNode
from fwd_model_node.node import ForwardModelNode
from phyre_models.interfaces import RolloutResult
from phyre_msgs.srv import Rollout, Score
from ros_glue import convert
from ros_glue.services import call, open_client


class MeetsASecondBatch:
    name, version = "meets_a_second_batch", "1"

    def __init__(self):
        self.inside = threading.Barrier(2, timeout=30)  # broken (an error) if alone for 30 s

    def rollout(self, batch):
        self.inside.wait()
        return RolloutResult(np.repeat(batch.context[:, -1:], batch.tau_prime, 1))

    def score_prefixes(self, frames, latents, actions, lengths):
        self.inside.wait()
        return np.zeros((len(lengths), len(frames)), np.float32)


rclpy.init()
servers = [ClassifierNode(), ForwardModelNode()]
for server in servers:
    (server.classifier if isinstance(server, ClassifierNode) else server.model).backend = \\
        MeetsASecondBatch()
user = rclpy.create_node("user")
executors = []
for node in servers + [user]:
    executor = MultiThreadedExecutor(num_threads=4)  # as run_node spins a node
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    executors.append(executor)
frames = convert.frames_to_msg(np.zeros((2, 1, 64, 64), np.uint8))
calls = {"score": (Score, "/classifier/score", lambda: Score.Request(rollouts=2, frames=frames)),
         "rollout": (Rollout, "/fwd/rollout", lambda: Rollout.Request(
             task_id="none", actions=convert.actions_to_msg(np.full((2, 3), 0.5)), context=frames,
             tau_prime=2))}
for name, (srv, service, request) in calls.items():
    client = open_client(user, srv, service)
    assert client.wait_for_service(timeout_sec=30), service
    answers = [None, None]

    def ask(i):
        answers[i] = call(client, request(), timeout=60, patience=60)
    both = [threading.Thread(target=ask, args=(i,)) for i in range(2)]
    for thread in both:
        thread.start()
    for thread in both:
        thread.join()
    print(name, *(int(a.success) for a in answers), *(a.message for a in answers if a.message))
for executor in executors:
    executor.shutdown()
"""


def test_model_nodes_serve_two_batches_at_once():
    with private_domain() as domain:
        out = subprocess.run([sys.executable, "-c", PROBE], env=ros_environment(domain),
                             capture_output=True, text=True, timeout=150)
    lines = dict(line.split(" ", 1) for line in out.stdout.splitlines() if " " in line)
    assert lines.get("score") == "1 1", out.stdout + out.stderr
    assert lines.get("rollout") == "1 1", out.stdout + out.stderr
