import pytest

from phyre_sim_node.creator import Task, TaskBuilder


def build_task(build, task_id="test:000") -> Task:
    """A hand-built task from a function that uses the template API on a TaskBuilder."""
    builder = TaskBuilder()
    build(builder)
    return Task(task_id, builder.objects, builder.goal)


@pytest.fixture
def make_task():
    return build_task
