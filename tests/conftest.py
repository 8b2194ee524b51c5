import pytest

from phyre_bench.creator import Task, TaskBuilder


def build_task(build, task_id="test:000") -> Task:
    """A hand-built task from a function that uses the template API on a TaskBuilder."""
    builder = TaskBuilder()
    build(builder)
    return Task(task_id, builder.objects, builder.goal)


def first_task(template: str) -> str:
    """The first task of ``template`` in the task set this process reads (a set keeps the ids of
    the grid points its selection passed, so which ids exist depends on the set)."""
    from phyre_bench.taskset import load_tasks

    return min(task_id for task_id in load_tasks() if task_id.startswith(f"{template}:"))


@pytest.fixture
def make_task():
    return build_task


# Tiny training data and a tiny Dec[Joint] checkpoint, shared by the learned-model tests.
TINY_DATA = {"train_tasks": 6, "val_tasks": 2, "val_k": 12, "resolution": 32}
TINY_JOINT = {"widths": [8, 16], "decoder_hidden": 8, "head_layers": 2}
TINY_OBJECT_MODELS = {
    "in": {"relation_hidden": 16, "relation_layers": 2, "effect_dim": 8, "object_hidden": 16,
           "object_layers": 2, "combine_hidden": 16},
    "tx": {"dim": 16, "heads": 2, "layers": 1, "feedforward": 32, "head_hidden": 16},
    "tx_cls": {"dim": 16, "heads": 2, "layers": 1, "feedforward": 32, "head_hidden": 16},
}


@pytest.fixture(scope="session")
def tiny_data_root(tmp_path_factory):
    return tmp_path_factory.mktemp("train_data")


@pytest.fixture(scope="session")
def tiny_data(tiny_data_root):
    from phyre_learning.dataset import DataConfig, build
    config = DataConfig(**TINY_DATA)
    return build(config, tiny_data_root / config.name, workers=1, progress=False)


@pytest.fixture
def data(tiny_data):
    return tiny_data


@pytest.fixture
def data_root(tiny_data_root):
    return tiny_data_root


@pytest.fixture(scope="session")
def joint_checkpoint(tmp_path_factory, tiny_data, tiny_data_root):
    from phyre_learning.training import make_config, train
    from phyre_models.registry import learner_class
    learner = learner_class("dec_joint")
    config = make_config(learner, "ball_within_template", 0, steps=2, batch=8, val_every=2,
                         checkpoint_every=2, data=TINY_DATA, model_args=TINY_JOINT)
    return train(learner, config, tmp_path_factory.mktemp("joint"),
                 tiny_data_root / tiny_data.config.name, progress=False, workers=1)


def pytest_collection_modifyitems(items):
    """Every test not marked ``slow`` is ``fast``: ``pytest -m fast`` runs them in under a minute;
    ``make test`` runs all."""
    for item in items:
        if "slow" not in item.keywords:
            item.add_marker(pytest.mark.fast)
