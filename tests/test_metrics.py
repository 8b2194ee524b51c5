"""AUCCESS, success@k (spec §5) on hand-computed cases, folds, and the baseline agents."""
import math

import numpy as np
import pytest

from phyre_bench import agents
from phyre_bench.folds import get_fold, parse_folds, stable_shuffle
from phyre_bench.metrics import auccess, success_at, success_curve

S, F, N = 1, -1, 0  # solved, failed, invalid (never counted)
W = [math.log(k + 1) - math.log(k) for k in range(1, 101)]


def test_auccess_first_try_is_one_and_never_is_zero():
    assert auccess([[S]]) == pytest.approx(1.0)
    assert auccess([[F] * 100]) == 0.0


def test_auccess_hand_computed():
    # Task A solved at attempt 2, task B at attempt 10, task C never.
    lists = [[F, S], [F] * 9 + [S], [F] * 100]
    s = np.array([(k >= 2) + (k >= 10) for k in range(1, 101)]) / 3
    expected = sum(w * sk for w, sk in zip(W, s)) / math.log(101)
    assert auccess(lists) == pytest.approx(expected)
    # closed form: (ln101 - ln2 + ln101 - ln10) / (3 ln101)
    assert auccess(lists) == pytest.approx((2 * math.log(101) - math.log(20)) / (3 * math.log(101)))
    assert success_at(lists, 1) == 0 and success_at(lists, 10) == pytest.approx(2 / 3)


def test_invalid_attempts_do_not_count():
    assert auccess([[N, N, S]]) == pytest.approx(1.0)
    assert success_curve([[N] * 50 + [F] * 99 + [S]])[99] == 1.0


def test_more_than_100_valid_attempts_is_an_error():
    with pytest.raises(ValueError):
        auccess([[F] * 101])


TASK_IDS = [f"{t:05d}:{i:03d}" for t in range(25) for i in range(100)]
CROSS_TEST = {0: "03,04,14,15,19", 1: "08,10,13,15,23", 2: "02,04,05,16,17", 3: "01,03,15,16,24",
              4: "09,15,18,19,20", 5: "00,02,08,16,18", 6: "02,10,16,18,19", 7: "04,07,11,14,15",
              8: "04,16,17,22,24", 9: "02,07,12,19,21"}


@pytest.mark.parametrize("setup", ["ball_within_template", "ball_cross_template"])
@pytest.mark.parametrize("seed", range(10))
def test_fold_sizes_and_disjointness(setup, seed):
    fold = get_fold(setup, seed, TASK_IDS)
    assert (len(fold.train), len(fold.dev), len(fold.test)) == (1600, 400, 500)
    assert len(set(fold.train) | set(fold.dev) | set(fold.test)) == 2500


@pytest.mark.parametrize("seed", range(10))
def test_cross_template_test_templates_match_phyre(seed):
    fold = get_fold("ball_cross_template", seed, TASK_IDS)
    assert sorted({t[3:5] for t in fold.test}) == CROSS_TEST[seed].split(",")


def test_within_template_keeps_20_test_tasks_per_template():
    fold = get_fold("ball_within_template", 0, TASK_IDS)
    counts = {}
    for t in fold.test:
        counts[t[:5]] = counts.get(t[:5], 0) + 1
    assert set(counts.values()) == {20} and len(counts) == 25


def test_stable_shuffle_is_md5_order():
    import hashlib
    items = ["b", "a", "c"]
    order = stable_shuffle(items, "x")
    assert order == sorted(items, key=lambda s: hashlib.md5((s + "x").encode()).hexdigest())


def test_parse_folds():
    assert parse_folds("0-9") == list(range(10)) and parse_folds("1,3") == [1, 3]
    with pytest.raises(ValueError):
        parse_folds("0-10")


def test_rand_skips_invalid_and_stops_at_first_solve():
    statuses = np.array([N, F, N, F, S, F])
    assert agents.rand_attempts(statuses) == [F, F, S]
    assert agents.rand_attempts(np.full(500, F)) == [F] * 100


def test_optimal_and_mem():
    statuses = np.array([F, N, F, S, F])
    assert agents.optimal_attempts(statuses, 3) == [F]
    assert agents.optimal_attempts(statuses, 4) == [S]
    train = np.array([[S, F, N, F], [S, S, F, N], [F, S, F, F]])
    scores = agents.mem_scores(train)
    np.testing.assert_allclose(scores, [2 / 4, 2 / 4, 0 / 3, 0 / 3])
    assert list(agents.ranked(scores)) == [0, 1, 2, 3]


def test_printed_figures_are_cut_never_rounded_up():
    from phyre_bench.figures import cut
    assert cut(71.48065, 1) == "71.4"
    assert cut(0.29 * 100, 0) == "29"  # 28.999999999999996: the product's error is not a cut
    assert cut(96.019, 2) == "96.01"
    assert cut(5.0, 2) == "5.00"
    assert cut(float("nan")) == "–"


def test_gains_keep_their_sign_and_are_cut_toward_zero():
    from phyre_bench.figures import signed_cut
    assert signed_cut(2.04, 1) == "+2.0" and signed_cut(0.0, 1) == "+0.0"
    assert signed_cut(-3.11, 1) == "-3.1"  # a loss is not made larger either
    assert signed_cut(float("nan"), 1) == "–"
