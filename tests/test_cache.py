"""The action cache: the fixed action list, statuses, resuming and extending."""
import numpy as np

from phyre_bench import cache as cache_mod
from phyre_bench.actions import mapping_reasons
from phyre_bench.cache import ActionCache, build_cache, cache_actions, task_statuses
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate


def test_actions_are_seeded_in_scene_and_prefix_stable():
    a = cache_actions(3000)
    assert a.dtype == np.float32 and a.shape == (3000, 3)
    assert (mapping_reasons(a) == "").all()
    np.testing.assert_array_equal(cache_actions(100), a[:100])
    first = np.random.RandomState(42).random_sample(3).astype(np.float32)
    if (mapping_reasons(first[None]) == "").all():
        np.testing.assert_array_equal(a[0], first)


def test_build_resume_and_extend(tmp_path, monkeypatch):
    ids = sorted(load_tasks())[:2]
    cache = build_cache(ids, 40, workers=1, work_dir=tmp_path, progress=False)
    tasks = load_tasks()
    for row, task_id in zip(cache.statuses, ids):
        expected = [simulate(tasks[task_id], a).status for a in cache.actions]
        assert list(row) == expected
    # Extending to 60 reuses the first 40 statuses: only the 20 new actions are simulated.
    calls = []
    real = cache_mod.task_statuses
    monkeypatch.setattr(cache_mod, "task_statuses",
                        lambda task, actions: calls.append(len(actions)) or real(task, actions))
    bigger = build_cache(ids, 60, workers=1, work_dir=tmp_path, progress=False)
    assert calls == [20, 20]
    np.testing.assert_array_equal(bigger.statuses[:, :40], cache.statuses)
    path = tmp_path / "c.npz"
    bigger.save(path)
    loaded = ActionCache.load(path)
    assert loaded.task_ids == ids and loaded.statuses_for(ids[1]).tolist() == \
        bigger.statuses[1].tolist()


def test_shipped_cache_matches_the_simulator_on_a_sample():
    cache = ActionCache.load()
    assert cache.num_actions == 1000
    np.testing.assert_array_equal(cache.actions, cache_actions(1000))
    tasks = load_tasks()
    rng = np.random.RandomState(0)
    for task_id in rng.choice(cache.task_ids, 5, replace=False):
        cols = rng.choice(1000, 20, replace=False)
        got = task_statuses(tasks[task_id], cache.actions[cols])
        np.testing.assert_array_equal(got, cache.statuses_for(task_id)[cols])


def test_extending_starts_from_an_existing_cache(tmp_path, monkeypatch):
    ids = sorted(load_tasks())[:1]
    small = build_cache(ids, 30, workers=1, work_dir=tmp_path / "a", progress=False)
    calls = []
    real = cache_mod.task_statuses
    monkeypatch.setattr(cache_mod, "task_statuses",
                        lambda task, actions: calls.append(len(actions)) or real(task, actions))
    # A new work directory: only the cache file tells what is known.
    bigger = build_cache(ids, 50, workers=1, work_dir=tmp_path / "b", progress=False,
                         start_from=small)
    assert calls == [20]
    np.testing.assert_array_equal(bigger.statuses[:, :30], small.statuses)
    # A changed task (different digest) is simulated from scratch.
    small.digests[0] = "something-else"
    build_cache(ids, 50, workers=1, work_dir=tmp_path / "c", progress=False, start_from=small)
    assert calls == [20, 50]
