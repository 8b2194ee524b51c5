"""The task set this process works on (``constants.TASK_SET``): 25 templates × 100 tasks (fewer only
where a template's grid holds fewer that pass) that load, render and start (without overlaps, where
its conventions reject them), and that the selection reproduces."""

import pytest

from phyre_bench.constants import BLUE, GREEN, PURPLE, TASK_SET
from phyre_bench.selection import (
    ACCEPTED,
    TASKS_PER_TEMPLATE,
    UNCHECKED,
    action_pool,
    evaluate_candidate,
    read_selection,
    selection_dir,
    selection_summary,
)
from phyre_bench.taskset import build_candidate, buildable_candidates, load_tasks, templates_of
from phyre_bench.world import World, initial_frame, initial_overlaps

TEMPLATE_IDS = [f"{i:05d}" for i in range(25)]
TEMPLATES = templates_of(TASK_SET)
SELECTION_DIR = selection_dir(TASK_SET)


def _template_tasks(template_id):
    tasks = [t for t in load_tasks().values() if t.template_id == template_id]
    if not tasks:
        pytest.skip(f"template {template_id} is not generated yet")
    return tasks


def test_all_25_templates_are_registered():
    assert sorted(TEMPLATES) == TEMPLATE_IDS


@pytest.mark.parametrize("template_id", TEMPLATE_IDS)
def test_template_has_100_valid_tasks(template_id):
    tasks = _template_tasks(template_id)
    if len(tasks) != 100:  # PHYRE keeps all that pass when its grid runs out before 100 do
        row = next(r for r in selection_summary() if r["template"] == template_id)
        assert len(tasks) < 100 and row["selected"] == row["passed"] == len(tasks), row
    for task in tasks:
        a, b = (task.objects[i] for i in task.goal)
        assert a.color == GREEN and a.dynamic
        assert b.color == (BLUE if b.dynamic else PURPLE)
        if TEMPLATES[template_id].conventions.skip_overlaps:
            assert initial_overlaps(task) == []
        frame = initial_frame(task)
        assert (frame == GREEN).any()
        World(task).step()


@pytest.mark.parametrize("template_id", TEMPLATE_IDS)
def test_tasks_rebuild_from_their_parameters(template_id):
    for task in _template_tasks(template_id):
        rebuilt = build_candidate(TEMPLATES[template_id], task.params, task.task_id)
        assert rebuilt.to_dict() == task.to_dict()


@pytest.mark.slow  # re-runs task selection for a sample
def test_regenerating_a_sample_reproduces_the_selection():
    # Re-evaluate a few logged candidates of every finished template (cheapest first) and compare
    # every logged number, accepted and rejected ones alike.
    checked = 0
    for template_id in TEMPLATE_IDS:
        if not (SELECTION_DIR / f"{template_id}.jsonl.gz").exists():
            continue
        records = read_selection(template_id)
        if all(r["verdict"] == UNCHECKED for r in records):  # taken without evaluation: the
            # window's first candidates that build, each of them selected
            assert [r["number"] for r in records] == \
                [n for n, _, _ in buildable_candidates(TEMPLATES[template_id], TASKS_PER_TEMPLATE)]
            assert all(r["selected"] for r in records)
            checked += 1
            continue
        records = sorted(records, key=lambda r: r["attempts"])
        sample = records[:1] + [r for r in records if r["verdict"] not in ACCEPTED][:1]
        pool = action_pool(TEMPLATES[template_id])
        for rec in sample:
            stats = evaluate_candidate(TEMPLATES[template_id], rec["number"], rec["params"], pool)
            fresh = {k: v for k, v in stats.__dict__.items()}
            expected = {k: rec[k] for k in fresh}
            assert fresh == expected, template_id
            checked += 1
    assert checked > 0
