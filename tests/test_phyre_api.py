"""PHYRE's Python API on this benchmark (phyre_ros/phyre_api.py): PHYRE's documented behaviours
(../shared/reference/phyre-python-api.md), and agent loops written only against the API that score
what `phyre-ros eval` scores on the same tasks."""
import math
from collections import Counter

import numpy as np
import pytest

import phyre_ros.phyre_api as phyre
from phyre_bench.baselines import EvalConfig, fold_attempts
from phyre_bench.cache import ActionCache
from phyre_bench.metrics import auccess
from phyre_bench.taskset import load_tasks

pytestmark = pytest.mark.fast


def test_statuses_keep_phyres_values_and_sign_convention():
    S = phyre.SimulationStatus
    assert [int(s) for s in S] == [-1, 0, 1, 2, 3]
    assert [s.is_solved() for s in S] == [False, False, True, True, True]
    assert [s.is_stably_solved() for s in S] == [False, False, False, False, True]
    assert S(np.int8(1)) is S.SOLVED and S.NOT_SOLVED.is_not_solved() and S(0).is_invalid()
    with pytest.raises(ValueError):
        S(4)


def test_folds_are_phyres_shape_and_unknown_setups_are_named():
    assert phyre.eval_setup_to_action_tier("ball_within_template") == "ball"
    for setup in phyre.MAIN_EVAL_SETUPS:
        train, dev, test = phyre.get_fold(setup, 0)
        assert sorted([*train, *dev, *test]) == sorted(load_tasks())  # a partition of the set
        if setup == "ball_within_template":  # a fifth of each template's tasks is its test share
            per_template = Counter(task_id[:5] for task_id in load_tasks())
            assert Counter(task_id[:5] for task_id in test) == \
                {template: n // 5 for template, n in per_template.items()}
        assert all(list(ids) == sorted(ids) for ids in (train, dev, test))
        assert not set(train) & set(test) and not set(dev) & set(test)
    with pytest.raises(ValueError, match="ball_cross_template, ball_within_template"):
        phyre.get_fold("two_balls_within_template", 0)
    with pytest.raises(KeyError, match="only ball"):
        phyre.initialize_simulator(test[:1], "two_balls")
    with pytest.raises(RuntimeError, match="unknown task ids: 99999:000"):
        phyre.initialize_simulator(["99999:000"], "ball")


def test_the_evaluator_counts_and_scores_as_phyres():
    evaluator = phyre.Evaluator(["a", "b"])
    assert not evaluator.maybe_log_attempt(0, phyre.SimulationStatus.INVALID_INPUT)
    assert evaluator.maybe_log_attempt(0, "1")  # statuses may come as numeric strings
    for _ in range(11):
        evaluator.maybe_log_attempt(1, -1)
    evaluator.maybe_log_attempt(1, phyre.SimulationStatus.SOLVED)  # solved at attempt 12
    assert len(evaluator) == 13 and evaluator.get_attempts_for_task(1) == 12
    normalised = evaluator.compute_all_metrics()
    assert normalised["independent_solved_by"][1] == 0.5
    assert normalised["independent_solved_by"][20] == 1.0
    raw = phyre.compute_metrics(evaluator._log)
    assert math.isclose(raw[phyre.AUCCESS_METRIC][12],
                        (math.log(13) + math.log(13) - math.log(12)) / math.log(13))
    # AUCCESS@100 is the mean of 1 − ln(k*)/ln(101) over tasks
    assert math.isclose(evaluator.get_aucess(),
                        (1 + 1 - math.log(12) / math.log(101)) / 2)
    for _ in range(88):
        evaluator.maybe_log_attempt(1, -1)
    with pytest.raises(AssertionError):  # the 101st valid attempt
        evaluator.maybe_log_attempt(1, -1)


def test_simulate_action_gives_phyres_arrays():
    train, _, _ = phyre.get_fold("ball_within_template", 0)
    simulator = phyre.initialize_simulator(train[:3], "ball")
    assert simulator.task_ids == train[:3] and simulator.action_space_dim == 3
    assert simulator.initial_scenes.shape == (3, 256, 256)
    assert simulator.initial_scenes.dtype == np.int64 and simulator.goals is None
    objects = simulator.initial_featurized_objects[0]
    assert objects.features.shape[0] == 1 and "RED" not in objects.colors
    actions = simulator.build_discrete_action_space(1000, seed=1)
    np.testing.assert_allclose(actions[0], [0.417, 0.720, 0.000114], atol=1e-3)
    cache = ActionCache.load()
    statuses = cache.statuses_for(train[0])
    failing = int(np.flatnonzero(statuses == -1)[0])
    run = simulator.simulate_action(0, cache.actions[failing], need_featurized_objects=True)
    assert run.status == phyre.SimulationStatus.NOT_SOLVED
    assert run.images.dtype == np.uint8 and run.images.shape[1:] == (256, 256)
    assert len(run.images) == len(run.featurized_objects.features) == 17  # steps 0, 60, …, 960
    assert run.featurized_objects.colors[-1] == "RED"  # the user's ball last
    assert run.featurized_objects.num_user_inputs == 1
    none = simulator.simulate_action(0, cache.actions[failing], stride=0)
    assert none.images.shape == (0, 256, 256)
    invalid = int(np.flatnonzero(statuses == 0)[0])
    out = simulator.simulate_action(0, cache.actions[invalid])
    assert out.status.is_invalid() and out.images is None and out.featurized_objects is None
    assert simulator.simulate_action(0, [1.5, 0.5, 0.5]).status.is_invalid()
    with pytest.raises(TypeError):
        simulator.simulate_action(0, [0.5, 0.5, 0.5, 0.5])
    solving = np.flatnonzero(statuses == 1)
    if len(solving):
        stable = simulator.simulate_action(0, cache.actions[solving[0]], need_images=False,
                                           stable=True)
        assert stable.status in (phyre.SimulationStatus.STABLY_SOLVED,
                                 phyre.SimulationStatus.UNSTABLY_SOLVED)


def test_a_random_agent_written_against_the_api_scores_what_phyre_ros_eval_scores():
    # PHYRE's tutorial loop, with the cache's actions (PHYRE's generator, seed 42) as the random
    # agent's draws: simulate each, log it, until 100 valid attempts or solved.
    _, _, test = phyre.get_fold("ball_within_template", 0)
    tasks = test[::20]  # one of each template
    simulator = phyre.initialize_simulator(tasks, "ball")
    evaluator = phyre.Evaluator(tasks)
    actions = simulator.build_discrete_action_space(1000, seed=42)
    for i in range(len(tasks)):
        for action in actions:
            status = simulator.simulate_action(i, action, need_images=False).status
            evaluator.maybe_log_attempt(i, status)
            if status.is_solved() or evaluator.get_attempts_for_task(i) == phyre.MAX_TEST_ATTEMPTS:
                break
    ours = fold_attempts(EvalConfig("rand", "ball_within_template", [0]), ActionCache.load(), 0)
    assert evaluator.get_aucess() == pytest.approx(auccess([ours[t] for t in tasks]), abs=1e-12)


def test_the_memoizing_agent_of_phyres_notebook_scores_what_phyre_ros_eval_scores():
    # Cross-template MEM from the cache: rank the cached actions by pos / (pos + neg + 1) over the
    # training pool (train + dev), then try them in that order on every test task.
    train, dev, test = phyre.get_fold("ball_cross_template", 0)
    cache = phyre.get_default_100k_cache("ball")
    statuses = cache.get_sample(train + dev)["simulation_statuses"]
    scores = (statuses > 0).sum(0) / ((statuses > 0).sum(0) + (statuses < 0).sum(0) + 1)
    order = np.argsort(-scores, kind="stable")
    evaluator = phyre.Evaluator(test)
    for i, task_id in enumerate(test):
        outcome = cache.load_simulation_states(task_id)
        for index in order:
            if evaluator.get_attempts_for_task(i) == phyre.MAX_TEST_ATTEMPTS:
                break
            evaluator.maybe_log_attempt(i, phyre.SimulationStatus(outcome[index]))
    ours = fold_attempts(EvalConfig("mem", "ball_cross_template", [0]), ActionCache.load(), 0)
    assert evaluator.get_aucess() == pytest.approx(auccess(list(ours.values())), abs=1e-12)


def test_observations_are_drawn_in_phyres_palette_top_row_first():
    scene = np.zeros((256, 256), np.int64)
    scene[0, :] = 2  # the bottom row: green
    rgb = phyre.observations_to_uint8_rgb(scene, user_input=[(3, 255)])
    assert rgb.shape == (256, 256, 3) and rgb.dtype == np.uint8
    assert tuple(rgb[-1, 10]) == (0x6B, 0xCE, 0xBB) and tuple(rgb[0, 10]) == (255, 255, 255)
    assert tuple(rgb[0, 3]) == (255, 0, 0)  # the user point at the top row
    solved = phyre.observations_to_float_rgb(scene, is_solved=True)
    assert solved.shape == (261, 256, 3) and solved.dtype == np.float64
    assert tuple(np.round(solved[2, 100] * 255)) == (11, 102, 35)
    assert tuple(solved[2, 2]) == (1.0, 1.0, 1.0)
    assert scene[0, 0] == 2  # the input is not changed
