"""Status-only early stopping never changes an outcome (checked against full 1000-step runs)."""
import numpy as np
import pytest

from phyre_bench.cache import cache_actions
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate, valid_mask

pytestmark = pytest.mark.slow  # 2,000 full simulations

PAIRS = 2000


def test_early_stop_equals_full_runs_on_2000_random_pairs():
    tasks = load_tasks()
    ids = sorted(tasks)
    rng = np.random.RandomState(7)
    actions = cache_actions(20000)
    checked = frames_checked = 0
    mismatches = []
    while checked < PAIRS:
        task = tasks[ids[rng.randint(len(ids))]]
        pick = actions[rng.choice(len(actions), 40, replace=False)]
        for a in pick[valid_mask(task, pick)][:4]:
            fast = simulate(task, a)
            full = simulate(task, a, early_stop=False)
            if fast.status != full.status:
                mismatches.append((task.task_id, a.tolist(), fast.status, full.status))
            checked += 1
            if checked % 200 == 0:  # frames and features too, on a tenth of the pairs
                f1 = simulate(task, a, frames=True, features=True)
                f2 = simulate(task, a, frames=True, features=True, early_stop=False)
                assert np.array_equal(f1.frames, f2.frames)
                assert np.array_equal(f1.features, f2.features)
                frames_checked += 1
    assert not mismatches, mismatches[:5]
    assert frames_checked == PAIRS // 200
