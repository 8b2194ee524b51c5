"""The faster world build and the direct low-resolution rendering change no output.

``tests/data/sim_fingerprints.json`` holds, for 2 tasks of every template, the outputs of the
simulator as it was before the speed-ups (revision 2b92ff6): status, steps and the sha256 of frames
and features, for solved, unsolved and invalid cached actions in several modes. Regenerate it only
for an intended change of the physics: ``python tests/test_sim_speedups.py``. The fingerprints are
of the spec task set's tasks and cache, whichever set the process reads: they record the engine,
which both sets share.
"""
import functools
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from phyre_bench import actions as act
from phyre_bench import native
from phyre_bench import world as world_module
from phyre_bench.cache import ActionCache
from phyre_bench.constants import INVALID, NOT_SOLVED, SOLVED, task_set_dir
from phyre_bench.render import downsample
from phyre_bench.taskset import load_tasks as load_task_file
from phyre_bench.world import BOX2D_LIKE, World, check_action, initial_frame, run_world, simulate, valid_mask

FINGERPRINTS = Path(__file__).parent / "data" / "sim_fingerprints.json"
TASKS_PER_TEMPLATE = 2
SOLVED_PER_TASK, NOT_SOLVED_PER_TASK, INVALID_PER_TASK = 3, 5, 2
OUT_OF_RANGE_ACTION = (0.5, 0.5, 1.5)
# Mode of the k-th valid action of a task: (frames, features, stride, early_stop, max_steps).
MODES = [(False, False, 60, True, 1000), (True, True, 60, True, 1000), (True, True, 60, False, 1000),
         (False, True, 7, True, 1000), (True, False, 60, True, 181)]
STATUS_ONLY = 0


FINGERPRINTED_SET = task_set_dir("spec")


@functools.cache
def shipped_cache() -> ActionCache:
    return ActionCache.load(FINGERPRINTED_SET / "action_cache_1000.npz")


def load_tasks():
    return load_task_file(FINGERPRINTED_SET / "tasks.json.gz")


def digest(array) -> str | None:
    if array is None:
        return None
    array = np.ascontiguousarray(array)
    header = f"{array.dtype.str}{array.shape}".encode()
    return hashlib.sha256(header + array.tobytes()).hexdigest()[:12]


def sample_jobs():
    """(task id, action, mode number) for every fingerprinted simulation, in a fixed order. The
    action is an index into the cache's actions, "out of range" or None (no ball)."""
    tasks, cache = load_tasks(), shipped_cache()
    by_template = {}
    for task_id in tasks:
        by_template.setdefault(task_id.split(":")[0], []).append(task_id)
    jobs = []
    for ids in by_template.values():
        for task_id in (ids[0], ids[len(ids) // 2]):
            statuses = cache.statuses_for(task_id)
            picked = []
            for status, count in ((SOLVED, SOLVED_PER_TASK), (NOT_SOLVED, NOT_SOLVED_PER_TASK),
                                  (INVALID, INVALID_PER_TASK)):
                picked += list(np.flatnonzero(statuses == status)[:count])
            for k, index in enumerate(picked):
                jobs.append((task_id, int(index), k + 1 if k + 1 < len(MODES) else STATUS_ONLY))
            jobs.append((task_id, "out of range", STATUS_ONLY))
        jobs.append((ids[0], None, 1))
    return jobs


def fingerprint(task_id, action, mode) -> list:
    """[task id, action, mode, status, steps, frames digest, features digest, initial frame digest]"""
    frames, features, stride, early_stop, max_steps = MODES[mode]
    task = load_tasks()[task_id]
    ball = OUT_OF_RANGE_ACTION if action == "out of range" else \
        None if action is None else shipped_cache().actions[action]
    result = simulate(task, ball, frames=frames, features=features, stride=stride,
                      early_stop=early_stop, max_steps=max_steps)
    return [task_id, action, mode, result.status, result.steps, digest(result.frames),
            digest(result.features), digest(initial_frame(task, ball)) if frames else None]


def compute_all() -> list[list]:
    return [fingerprint(*job) for job in sample_jobs()]


def test_simulations_are_bit_identical_to_the_recorded_fingerprints():
    recorded = json.loads(FINGERPRINTS.read_text())
    assert len(recorded) > 25 * TASKS_PER_TEMPLATE * 8
    mismatches = [row[:3] for row in recorded if fingerprint(*row[:3]) != row]
    assert not mismatches, mismatches[:5]


def valid_ball_jobs(every: int):
    """(task id, cache action index, task, ball) of every ``every``-th fingerprinted job whose
    cached action places a ball."""
    cache = shipped_cache()
    for task_id, action, _ in sample_jobs()[::every]:
        if not isinstance(action, int):
            continue
        task = load_tasks()[task_id]
        ball = check_action(task, cache.actions[action])[0]
        if ball is not None:
            yield task_id, action, task, ball


class StepByStep:
    """A World seen only through run_world's generic interface, so run_world takes it one step at a
    time instead of World's block loop."""

    def __init__(self, world):
        self.step, self.goal_holds = world.step, world.goal_holds
        self.frozen, self.damp_rotation = world.frozen, world.damp_rotation
        self.render, self.features = world.render, world.features


@pytest.mark.parametrize("max_steps,early_stop,recorded,stride", [
    (1000, True, False, 60), (1000, False, False, 60), (185, True, False, 60), (9, True, False, 60),
    (11, False, False, 60), (1, True, False, 60), (1000, True, True, 60), (1000, False, True, 60),
    (721, True, True, 60), (181, True, True, 30), (1, True, True, 60)])
def test_the_compiled_loop_equals_the_step_by_step_loop(max_steps, early_stop, recorded, stride):
    """Status and steps, and with ``recorded`` the frames and features, of World's block loop
    equal those of the step-by-step loop."""
    for task_id, action, task, ball in valid_ball_jobs(9):
        runs = [run_world(world, early_stop=early_stop, max_steps=max_steps, frames=recorded,
                          features=recorded, stride=stride)
                for world in (World(task, ball), StepByStep(World(task, ball)))]
        fast, slow = runs
        assert (fast.status, fast.steps) == (slow.status, slow.steps), (task_id, action)
        if recorded:
            assert np.array_equal(fast.frames, slow.frames), (task_id, action)
            assert np.array_equal(fast.features, slow.features), (task_id, action)


def test_the_compiled_loop_equals_the_step_by_step_loop_with_box2d_like_physics():
    """Box2D-like physics reads two-ball distances ahead of the position update and stops slow
    bounces in a contact callback: the compiled loop follows both."""
    compared = 0
    for task_id, action, task, ball in valid_ball_jobs(5):
        fast, slow = (run_world(world, frames=True, features=True)
                      for world in (World(task, ball, BOX2D_LIKE),
                                    StepByStep(World(task, ball, BOX2D_LIKE))))
        assert (fast.status, fast.steps) == (slow.status, slow.steps), (task_id, action)
        assert np.array_equal(fast.frames, slow.frames), (task_id, action)
        compared += 1
    assert compared > 25


def test_an_error_while_recording_reaches_the_caller():
    task = load_tasks()["00000:000"]
    world = World(task, check_action(task, shipped_cache().actions[0])[0])

    def record(copies):
        raise MemoryError("no room for the frame")

    with pytest.raises(MemoryError, match="no room for the frame"):
        world.run_blocks(True, 1000, record)


def test_without_a_compiler_run_world_steps_and_paints_in_python_to_the_same_results(monkeypatch):
    jobs = [job for job in sample_jobs()[::7] if isinstance(job[1], int)]
    compiled = [fingerprint(*job) for job in jobs]
    monkeypatch.setattr(native, "lib", None)
    world_module._STATIC_LAYERS.clear()  # static layers painted again, by numpy
    assert [fingerprint(*job) for job in jobs] == compiled


@pytest.mark.parametrize("resolution", [256, 64, 32, 1])
def test_the_compiled_painter_paints_what_numpy_paints(monkeypatch, resolution):
    """Frames along runs, the static layers among them, at each resolution: pixel for pixel."""
    cache, frames = shipped_cache(), {}
    jobs = [(task_id, action) for task_id, action, _ in sample_jobs()[::4]
            if isinstance(action, int)]
    for painter in ("compiled", "numpy"):
        if painter == "numpy":
            monkeypatch.setattr(native, "lib", None)
        world_module._STATIC_LAYERS.clear()
        frames[painter] = [simulate(load_tasks()[task_id], cache.actions[action], frames=True,
                                    stride=30, resolution=resolution).frames
                           for task_id, action in jobs]
    drawn = [f for f in frames["compiled"] if f is not None]
    assert sum(len(f) for f in drawn) > 500
    for (task_id, action), mine, theirs in zip(jobs, frames["compiled"], frames["numpy"]):
        assert (mine is None) == (theirs is None)
        assert mine is None or np.array_equal(mine, theirs), (task_id, action)


def test_check_action_agrees_with_the_vectorised_validity():
    actions = shipped_cache().actions[:300]
    for ids in (sorted(load_tasks())[k::100] for k in (0, 57)):
        for task_id in ids:
            task = load_tasks()[task_id]
            single = [check_action(task, a)[0] is not None for a in actions]
            assert single == valid_mask(task, actions).tolist(), task_id


def test_the_scalar_ball_mapping_equals_the_vectorised_one():
    """quantised_ball gives mapping_reasons' reason and quantise's ball, bit for bit, on random,
    edge and invalid actions."""
    rng = np.random.default_rng(0)
    edges = [0.0, 1.0, 1e-9, 1 - 1e-9, 0.5, np.nan, np.inf, -0.0, -1e-12, 1 + 1e-12]
    actions = np.concatenate([rng.random((3000, 3)), rng.choice(edges, (500, 3)),
                              rng.uniform(-0.2, 1.2, (500, 3))])
    reasons = act.mapping_reasons(actions)
    balls = act.quantise(act.to_pixels(actions))
    for action, reason, ball in zip(actions, reasons, balls):
        single, why = act.quantised_ball(action)
        assert why == reason, action
        if not reason:
            assert np.array_equal(np.array(single), ball), action
    with pytest.raises(ValueError, match="3 components"):
        act.quantised_ball([0.5, 0.5])


def test_rendering_at_a_lower_resolution_equals_downsampling_the_full_frames():
    cache, compared = shipped_cache(), 0
    for task_id, action, _ in sample_jobs()[::10]:
        if not isinstance(action, int):
            continue
        task, ball = load_tasks()[task_id], cache.actions[action]
        full = simulate(task, ball, frames=True, stride=30).frames
        if full is None:  # an invalid action
            continue
        start = initial_frame(task, ball)
        for resolution in (32, 64, 128):
            low = simulate(task, ball, frames=True, stride=30, resolution=resolution).frames
            assert np.array_equal(low, downsample(full, resolution)), (task_id, action, resolution)
            assert np.array_equal(initial_frame(task, ball, resolution), downsample(start, resolution))
        compared += len(full)
    assert compared > 500


if __name__ == "__main__":
    FINGERPRINTS.parent.mkdir(exist_ok=True)
    FINGERPRINTS.write_text("[\n" + ",\n".join(json.dumps(row) for row in compute_all()) + "\n]\n")
    print("wrote", FINGERPRINTS)


def test_frames_drawn_together_equal_frames_drawn_one_by_one():
    """``World.render_poses`` paints a run's frames in one pass from the poses recorded along it;
    each must be what drawing that frame's moving objects, moved to their world parts one by one
    (``shapes.world_parts``), into its own copy of the static layer gives, static objects of a
    higher draw rank staying on top of moving ones."""
    tasks, cache = load_tasks(), shipped_cache()
    firsts = {}
    for task_id in tasks:
        firsts.setdefault(task_id.split(":")[0], task_id)
    static_on_top = 0
    for task_id in firsts.values():
        task = tasks[task_id]
        action = cache.actions[int(np.flatnonzero(cache.statuses_for(task_id) != INVALID)[0])]
        world = World(task, check_action(task, action)[0])
        static_on_top += max(world._static_ranks, default=-1) > min(world._dynamic_ranks)
        poses = []
        for _ in range(6):
            poses.append(world.moving_poses())
            for _ in range(40):
                world.step()
        # The moving objects shifted over the whole scene as well, so that they cross static ones.
        start = world.moving_poses()
        poses += [start + (dx, dy, 0.0) for dx in range(-200, 201, 50) for dy in range(-200, 201, 50)]
        for resolution in (256, 64):
            together = world.render_poses(np.stack(poses), resolution)
            layer = world.static_layer(resolution)
            for frame, pose in zip(together, poses):
                alone = layer.copy()
                alone.draw_all(world._parts_of(world._dynamic_ranks, pose), world._dynamic_ranks)
                assert np.array_equal(frame, alone.image), (task_id, resolution)
    assert static_on_top >= 5  # the rank rule is exercised, not only plain overpainting


@pytest.mark.parametrize("count,skip", [(0, 3), (1, 0), (5, 3), (17, 0), (20, 2)])
def test_frames_drawn_into_an_array_are_the_runs_frames_padded(count, skip):
    """``frames_into`` (the oracle's rollout rows): the frames after the skipped ones, padded with
    the last, as drawing them and padding would give, in the block loop and the step-by-step one."""
    from phyre_bench.batch import padded
    compared = 0
    for task_id, action, task, ball in valid_ball_jobs(6):
        drawn = run_world(World(task, ball), frames=True, skip_frames=skip,
                          max_frames=skip + count).frames[:count]
        for world in (World(task, ball), StepByStep(World(task, ball))):
            out = np.full((count, 256, 256), 99, np.uint8)
            result = run_world(world, skip_frames=skip, frames_into=out)
            assert result.frames is out
            assert np.array_equal(out, padded(drawn, count)), (task_id, action)
        compared += 1
    assert compared > 30


@pytest.mark.parametrize("count,skip,resolution", [(1, 0, 64), (3, 0, 256), (10, 3, 64), (7, 10, 32)])
def test_a_batch_painted_in_one_pass_equals_its_runs_drawn_one_by_one(count, skip, resolution):
    """``simulate_batch`` (the simulator node's and the oracle's batches) paints all its runs'
    frames in one pass after the last run: each row must be that action's run drawn alone, and an
    invalid action's row stays as it was; statuses and object states are the runs' own."""
    from phyre_bench.world import simulate_batch
    tasks, cache = load_tasks(), shipped_cache()
    for task_id in list(tasks)[::150]:
        statuses = cache.statuses_for(task_id)
        picks = [int(i) for s in (SOLVED, NOT_SOLVED, INVALID) for i in
                 np.flatnonzero(statuses == s)[:3]]
        actions = cache.actions[picks]
        out = np.full((len(actions), count, resolution, resolution), 99, np.uint8)
        steps = (skip + count - 1) * 60 + 1
        together = simulate_batch(tasks[task_id], actions, out, features=[True, False] * 5,
                                  max_steps=steps, skip_frames=skip, resolution=resolution)
        for k, (action, result) in enumerate(zip(actions, together)):
            alone = np.full((count, resolution, resolution), 99, np.uint8)
            single = simulate(tasks[task_id], action, features=k % 2 == 0, max_steps=steps,
                              skip_frames=skip, resolution=resolution, frames_into=alone)
            assert result.status == single.status and result.steps == single.steps
            assert np.array_equal(out[k], alone), (task_id, k)
            if single.status == INVALID:
                assert (out[k] == 99).all()
            else:
                assert np.array_equal(result.features, single.features)
                assert (result.features is None) == (k % 2 == 1)


def test_a_batch_without_the_compiler_gives_the_same_rows(monkeypatch):
    from phyre_bench.world import simulate_batch
    tasks, cache = load_tasks(), shipped_cache()
    task_id = next(iter(tasks))
    actions = cache.actions[:12]
    compiled = np.zeros((12, 3, 64, 64), np.uint8)
    simulate_batch(tasks[task_id], actions, compiled, max_steps=121, resolution=64)
    monkeypatch.setattr(native, "lib", None)
    plain = np.zeros_like(compiled)
    simulate_batch(tasks[task_id], actions, plain, max_steps=121, resolution=64)
    assert compiled.any() and np.array_equal(compiled, plain)
    with pytest.raises(ValueError, match="C-contiguous"):
        simulate_batch(tasks[task_id], actions, compiled[:, ::2], resolution=64)
