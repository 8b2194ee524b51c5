"""One registry: a model is one file and one registry entry. A toy model written to a temporary
module, outside the project, goes through train → checkpoint → a real forward-model node, and the
CLI's help names it, without any other file knowing it."""
import importlib
import os
import sys

import numpy as np
import pytest

from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate
from phyre_learning.training import make_config, train
from phyre_models import ModelSpec, registry

from .conftest import TINY_DATA

TOY_MODULE = '''
"""A toy forward model: it repeats the last context frame, and learns one useless weight."""
import numpy as np
from torch import nn

from phyre_models.interfaces import RolloutResult
from phyre_models.learned.learner import Learner
from phyre_models.registry import add_learner


class ToyLearner(Learner):
    name, kind = "toy_repeat", "forward"
    PRESETS = {"cpu": {"train": {"steps": 2, "batch": 4}, "model": {}}}

    def build(self, args):
        return nn.Linear(1, 1)

    def loss(self, batch):
        loss = (self.net(batch["labels"][:, None]) ** 2).mean()
        return loss, {"l2": loss.item()}

    def val_rollout(self, batch):
        return batch["frames"][:, 3:5], batch["frames"][:, 3:5]

    def rollout(self, batch):
        return RolloutResult(np.repeat(batch.context[:, -1:], batch.tau_prime, axis=1))


add_learner(ToyLearner, "a toy: repeats the last context frame")
'''


@pytest.fixture
def toy_model(tmp_path, monkeypatch):
    """The toy model's module on the Python path of this process and of the nodes it starts; the
    registry as it was once the test ends."""
    (tmp_path / "toy_plugin.py").write_text(TOY_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(tmp_path),
                                                                   os.environ.get("PYTHONPATH")])))
    monkeypatch.setattr(registry, "_ENTRIES", dict(registry.entries()))
    try:
        yield importlib.import_module("toy_plugin")
    finally:
        sys.modules.pop("toy_plugin", None)


@pytest.mark.slow
def test_a_toy_model_in_its_own_module_trains_and_serves_a_node(toy_model, tmp_path, data,
                                                                  data_root):
    from domain_coordinator import domain_id

    from phyre_msgs.srv import Load, Rollout
    from phyre_ros.cli import build_parser
    from phyre_ros.graph import Graph, graph_overrides
    from phyre_ros.launch import NodeSpec
    from ros_glue import convert
    from ros_glue.services import call, open_client

    assert "toy_repeat" in registry.names("train") and "toy_repeat" in registry.names("forward")
    train_help = next(a for a in build_parser()._actions if a.dest == "command") \
        .choices["train"].format_help()
    assert "toy_repeat" in train_help  # the CLI's help reads the registry

    learner = registry.learner_class("toy_repeat")
    config = make_config(learner, "ball_within_template", 0, data=TINY_DATA, val_every=2,
                         checkpoint_every=2)
    checkpoint = train(learner, config, tmp_path / "run", data_root / data.config.name,
                       progress=False, workers=1)

    task_id = sorted(load_tasks())[0]
    task = load_tasks()[task_id]
    actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)
    context = np.stack([simulate(task, a, frames=True).frames[:2] for a in actions])
    request = Rollout.Request(task_id=task_id, actions=convert.actions_to_msg(actions),
                              context=convert.frames_to_msg(context), tau_prime=3)
    spec = NodeSpec("fwd", "fwd", graph_overrides(ModelSpec("toy_repeat", str(checkpoint)),
                                                  None)["fwd"])
    with domain_id() as domain, Graph(tmp_path / "graph", [spec], domain) as graph:
        client = open_client(graph.node, Rollout, "/fwd/rollout")
        response = call(client, request, 60)
        assert response.success and response.model == "toy_repeat"
        assert response.model_version == "r32-step2"  # 32 px training data, 2 steps
        predicted = convert.frames_from_msg(response.predicted, (2, 3))
        np.testing.assert_array_equal(predicted, np.repeat(context[:, -1:], 3, axis=1))
        loaded = call(open_client(graph.node, Load, "/fwd/load"),
                      Load.Request(spec=f"toy_repeat:{checkpoint}"), 60)
        assert loaded.success and loaded.name == "toy_repeat"


def test_a_model_name_can_be_registered_once_only(toy_model):
    with pytest.raises(ValueError, match="registered twice"):
        registry.add_learner(type("Other", (toy_model.ToyLearner,), {"__module__": "elsewhere"}),
                             "the same name from another module")


def test_model_specs_are_parsed_once_and_refused_clearly():
    assert ModelSpec.parse("dec_joint:runs/x/best.pt") == ModelSpec("dec_joint", "runs/x/best.pt")
    assert str(ModelSpec.parse("oracle")) == "oracle"
    with pytest.raises(ValueError, match="names no model"):
        ModelSpec.parse(":x.pt")
    with pytest.raises(ValueError, match="takes no checkpoint"):
        registry.make_forward_model("oracle:x.pt")
    with pytest.raises(ValueError, match="unknown classifier 'nope'"):
        registry.make_classifier("nope")
