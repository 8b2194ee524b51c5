"""The forward-model / classifier / search cores, without ROS."""
from dataclasses import replace

import numpy as np
import pytest

from phyre_bench.batch import context_states, simulate_many
from phyre_bench.cache import SHIPPED_CACHE, ActionCache, build_cache
from phyre_bench.constants import GREEN, NOT_SOLVED, PURPLE, SOLVED
from phyre_bench.fpa import fpa
from phyre_bench.render import downsample, upsample
from phyre_bench.taskset import load_tasks
from phyre_models import ModelSpec, RolloutBatch, make_classifier, make_forward_model
from phyre_models.registry import context_resolution
from phyre_models.touch import longest_run, touching
from search_node.pipeline import InProcessPipeline
from search_node.search import SearchConfig, check_config, run_search, run_sweep, select_tasks


def test_touch_detects_adjacent_pixels_and_runs():
    frames = np.zeros((1, 5, 256, 256), np.uint8)
    frames[0, :, 5, 2:5] = PURPLE
    frames[0, 1:4, 6, 3] = GREEN  # right above the purple bar in frames 1..3
    frames[0, 4, 9, 9] = GREEN  # far away in frame 4
    flags = touching(frames)
    assert flags.tolist() == [[False, True, True, True, False]]
    assert longest_run(flags).tolist() == [3]
    assert make_classifier("touch").score(frames)[0] == pytest.approx(0.9 + 0.1 * 3 / 5)
    # Its reach is in 256-px pixels: smaller frames would be judged by another rule.
    with pytest.raises(ValueError, match="256-px"):
        make_classifier("touch").score(frames[..., ::4, ::4])


def test_unknown_backends_are_errors():
    with pytest.raises(ValueError):
        make_forward_model("nonsense")
    with pytest.raises(ValueError):
        make_classifier("touch:some.ckpt")


def test_oracle_predicts_the_true_future_and_static_repeats():
    tasks = load_tasks()
    task = tasks[sorted(tasks)[0]]
    actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)
    _, frames, _ = simulate_many(task.task_id, actions, 8)
    batch = RolloutBatch(task, actions, frames[:, :3], tau_prime=5)
    oracle = make_forward_model("oracle").rollout(batch).frames
    assert oracle.shape == (2, 5, 256, 256)
    np.testing.assert_allclose(fpa(oracle, frames[:, 3:8]), 1.0)
    static = make_forward_model("static").rollout(batch).frames
    assert (static == frames[:, 2:3]).all()
    with pytest.raises(ValueError):
        RolloutBatch(task, actions, frames[:1, :3], tau_prime=5)


def test_the_oracle_draws_no_context_yet_gives_the_whole_runs_frames(monkeypatch):
    """The oracle skips drawing the τ context frames (simulate's skip_frames); its rollout is still
    the whole run's frames after the context, padded with the last, also for runs that end (solved,
    or everything asleep) within the context."""
    from phyre_bench.batch import padded
    from phyre_bench.constants import INVALID
    from phyre_bench.world import World, simulate
    cache, tasks = ActionCache.load(), load_tasks()
    oracle = make_forward_model("oracle")
    drawn, moving_shapes = [], World._moving_shapes

    def counted(world, poses, *args):  # the painter's input: every pose drawn, of all runs
        drawn.append(len(poses))
        return moving_shapes(world, poses, *args)
    checked = solved = 0
    for task_id in cache.task_ids[::500]:
        statuses = cache.statuses_for(task_id)[:1000]
        valid = np.flatnonzero(statuses != INVALID)
        rows = np.concatenate([valid[statuses[valid] == SOLVED][:3], valid[:3]])
        actions = cache.actions[:1000][rows]
        solved += int((statuses[rows] == SOLVED).sum())
        for tau, tau_prime in ((3, 10), (10, 7)):
            _, context, _ = simulate_many(task_id, actions, tau, frames_only=True)
            drawn.clear()
            with monkeypatch.context() as patch:
                patch.setattr(World, "_moving_shapes", counted)
                rollout = oracle.rollout(RolloutBatch(tasks[task_id], actions, context,
                                                      tau_prime)).frames
            # the context's poses were not drawn (most runs move on through all τ + τ′ frames)
            assert 0 < sum(drawn) <= len(actions) * tau_prime
            for action, predicted in zip(actions, rollout):
                whole = simulate(tasks[task_id], action, frames=True).frames
                assert np.array_equal(predicted, padded(whole, tau + tau_prime)[tau:])
                checked += 1
    assert checked >= 50 and solved >= 5


def test_frames_only_runs_give_the_same_frames():
    from phyre_bench.cache import ActionCache
    cache = ActionCache.load()
    # A solved and some unsolved actions of an easy task, and an invalid one.
    task_id = cache.task_ids[0]
    statuses = cache.statuses_for(task_id)
    picks = [int(np.flatnonzero(statuses == s)[0]) for s in (1, -1, 0)]
    actions = cache.actions[picks + list(range(10))]
    full_status, full, _ = simulate_many(task_id, actions, 4)
    fast_status, fast, _ = simulate_many(task_id, actions, 4, frames_only=True)
    np.testing.assert_array_equal(fast, full)
    assert ((fast_status == 0) == (full_status == 0)).all()
    assert full_status[0] == 1  # the solved action really is solved when run to the end


def test_oracle_touch_search_beats_random_on_a_small_fold(tmp_path):
    cfg = SearchConfig(tasks_per_template=1, k=40, tau=1, tau_prime=14, batch=20, gt_samples=2)
    tasks = load_tasks()
    fold_ids = select_tasks(cfg, list(tasks))[:4]
    cache = build_cache(fold_ids, 100, workers=1, work_dir=tmp_path, progress=False)
    recorded = []
    report = run_search(cfg, cache, InProcessPipeline("oracle", "touch"), record=recorded.append,
                        task_ids=fold_ids)
    assert report["num_tasks"] == 4
    assert report["auccess"] >= report["rand_auccess"] - 1e-9
    assert report["auccess"] <= report["optimal_auccess"] + 1e-9
    valid = sum(int((cache.statuses_for(t)[:40] != 0).sum()) for t in fold_ids)
    assert len(recorded) == valid  # every rolled-out action is recorded once
    assert sum(r.gt_frames is not None for r in recorded) == 2 * 4


def test_a_sweep_from_one_rollout_equals_one_run_per_tau_prime(tmp_path):
    cfg = SearchConfig(tasks_per_template=1, k=30, tau=1, tau_prime=6, batch=16, gt_samples=2)
    fold_ids = select_tasks(cfg, list(load_tasks()))[3:6]
    cache = build_cache(fold_ids, 60, workers=1, work_dir=tmp_path, progress=False)
    pipeline = InProcessPipeline("oracle", "touch")
    recorded = []
    sweep = run_sweep(cfg, cache, pipeline, (0, 2, 6), record=lambda t, r: recorded.append((t, r)),
                      task_ids=fold_ids)
    assert sorted(sweep) == [0, 2, 6]
    for tau_prime, report in sweep.items():
        alone = run_search(replace(cfg, tau_prime=tau_prime), cache, pipeline, task_ids=fold_ids)
        assert report["attempts"] == alone["attempts"] and report["auccess"] == alone["auccess"]
        assert report["config"]["tau_prime"] == tau_prime
        rollouts = [r for t, r in recorded if t == tau_prime]
        assert {r.predicted.shape[0] for r in rollouts if r.predicted is not None} == {tau_prime}
        assert {r.gt_frames.shape[0] for r in rollouts if r.gt_frames is not None} == {tau_prime}
    scores = {t: [r.score for u, r in recorded if u == t] for t in sweep}
    assert scores[0] != scores[6]  # the longer prefix is really scored, not the same one again


def test_a_latent_classifier_ranks_the_same_without_the_frames_it_never_reads(tmp_path,
                                                                              joint_checkpoint):
    """predicted_frames="sampled": the forward model decodes only the FPA samples' frames, the
    classifier gets the context and the latents, and every score stays bit for bit the same."""
    cfg = SearchConfig(tasks_per_template=1, k=30, tau=1, tau_prime=4, batch=16, gt_samples=2)
    fold_ids = select_tasks(cfg, list(load_tasks()))[:2]
    cache = build_cache(fold_ids, 60, workers=1, work_dir=tmp_path, progress=False)
    pipeline = InProcessPipeline(f"dec_joint:{joint_checkpoint}", f"conv3d_latent:{joint_checkpoint}")
    runs = {}
    for frames in ("all", "sampled"):
        recorded = []
        report = run_search(replace(cfg, predicted_frames=frames, record_frames="all"), cache,
                            pipeline, record=recorded.append, task_ids=fold_ids)
        runs[frames] = report, recorded
    (full, all_rec), (lean, lean_rec) = runs["all"], runs["sampled"]
    assert lean["attempts"] == full["attempts"]
    assert [r.score for r in lean_rec] == [r.score for r in all_rec]
    assert all(r.predicted is not None for r in all_rec)
    made = [r for r in lean_rec if r.predicted is not None]
    assert len(made) == 2 * 2 and all(r.gt_frames is not None for r in made)
    by_action = {(r.task_id, tuple(r.action)): r.predicted for r in all_rec}
    assert all((by_action[(r.task_id, tuple(r.action))] == r.predicted).all() for r in made)


def test_the_log_holds_the_fpa_samples_predicted_frames_unless_asked_for_all(tmp_path):
    """record_frames: the default log keeps the predicted frames of the FPA samples only (every
    rollout is still recorded, with its score); "all" keeps every rollout's. The scores and the
    samples' frames are the same either way."""
    cfg = SearchConfig(tasks_per_template=1, k=30, tau=1, tau_prime=3, batch=16, gt_samples=2)
    fold_ids = select_tasks(cfg, list(load_tasks()))[:2]
    cache = build_cache(fold_ids, 30, workers=1, work_dir=tmp_path, progress=False)
    pipeline = InProcessPipeline("oracle", "touch")
    logs = {}
    for kept in ("sampled", "all"):
        logs[kept] = []
        run_search(replace(cfg, record_frames=kept), cache, pipeline, record=logs[kept].append,
                   task_ids=fold_ids)
    lean, full = logs["sampled"], logs["all"]
    assert len(lean) == len(full) > 2 * 2
    assert [r.score for r in lean] == [r.score for r in full]
    assert all(r.predicted is not None for r in full)
    kept = [r for r in lean if r.predicted is not None]
    assert len(kept) == 2 * 2 and all(r.gt_frames is not None for r in kept)
    assert all(r.context is not None for r in lean)
    frames = {(r.task_id, tuple(r.action)): r.predicted for r in full}
    assert all(np.array_equal(frames[(r.task_id, tuple(r.action))], r.predicted) for r in kept)


def test_a_frame_classifier_refuses_a_batch_without_predicted_frames():
    from phyre_models.interfaces import check_frameless_request
    touch = make_classifier("touch")
    check_frameless_request(touch, 11, None, [11])  # every frame is there
    with pytest.raises(ValueError, match="touch scores predicted frames"):
        check_frameless_request(touch, 1, None, [11])


def _touching_on_whole_frames(frames):
    """The touch rule on every pixel of every frame (what ``touching`` must equal)."""
    from phyre_bench.constants import BLUE
    from phyre_models.touch import REACH, _dilate
    green = _dilate(frames == GREEN, REACH)
    return (green & ((frames == BLUE) | (frames == PURPLE))).any(axis=(-2, -1))


@pytest.mark.parametrize("compiled", [True, False])
def test_touch_judged_near_green_equals_the_whole_frame_rule(compiled, monkeypatch):
    from phyre_bench import native
    assert native.lib is not None  # this machine builds it: both paths are tested
    if not compiled:
        monkeypatch.setattr(native, "lib", None)
    rng = np.random.default_rng(0)
    from phyre_bench.constants import BLUE
    frames = np.zeros((40, 6, 32, 32), np.uint8)
    for frame in frames.reshape(-1, 32, 32):  # small blobs of every colour, some at the edges
        for color in (GREEN, BLUE, PURPLE, 3):
            y, x = rng.integers(0, 32, 2)
            frame[y:y + rng.integers(1, 5), x:x + rng.integers(1, 5)] = color
    assert (touching(frames) == _touching_on_whole_frames(frames)).all()
    from phyre_bench.cache import ActionCache
    cache = ActionCache.load()  # six solving and six failing actions: frames that touch and not
    task_id = sorted(load_tasks())[40]
    statuses = cache.statuses_for(task_id)
    actions = cache.actions[np.concatenate([np.flatnonzero(statuses == SOLVED)[:6],
                                            np.flatnonzero(statuses == NOT_SOLVED)[:6]])]
    _, real, _ = simulate_many(task_id, actions, 12)
    assert (touching(real) == _touching_on_whole_frames(real)).all()
    assert touching(real).any() and not touching(real).all()


def test_a_long_search_keeps_only_the_batches_under_way_in_memory():
    """Finished batches are dropped: a fold's latents (~7 GB for Dec[Joint]) would not fit."""
    import gc
    import weakref

    from phyre_bench.cache import ActionCache

    class Pipeline:  # what a pipeline returns, with every latents array watched
        def __init__(self):
            self.latents = []

        def simulate(self, task_id, actions, frames, resolution=256, to_end=False):
            return np.ones(len(actions), np.int8), np.zeros((len(actions), frames, 8, 8), np.uint8)

        def rollout(self, task_id, actions, context, tau_prime, frames_for=None):
            latents = np.zeros((len(actions), 1 + tau_prime, 4))
            self.latents.append(weakref.ref(latents))
            return np.zeros((len(actions), tau_prime, 8, 8), np.uint8), latents, "m", "v"

        def score(self, context, predicted, latents, actions, lengths):
            return np.zeros((len(lengths), len(actions)))

    pipeline, alive = Pipeline(), []

    def progress(done, total, task_id):
        gc.collect()
        alive.append(sum(ref() is not None for ref in pipeline.latents))

    cache = ActionCache.load()
    cfg = SearchConfig(k=200, tau=1, tau_prime=3, batch=10)
    run_search(cfg, cache, pipeline, progress=progress, task_ids=cache.task_ids[:30])
    assert len(pipeline.latents) > 200
    assert max(alive) <= 3 * 2 + 1  # the overlap's window, not every batch so far


@pytest.mark.parametrize("fwd", ["dec_joint", "oracle"])
def test_context_drawn_at_the_models_size_scores_the_same(tmp_path, joint_checkpoint, fwd):
    """The launcher draws context frames at the size both models work at (32 px for the tiny
    Dec[Joint] and its classifier, which scores the oracle's frames too); scores, attempts and
    the predictions are bit for bit those of 256-px context frames: Dec[Joint]'s repeated back up
    to 256 px, the oracle's the very pixels of its 256-px frames that a 32-px model keeps."""
    joint = ModelSpec("dec_joint", str(joint_checkpoint))
    latent = ModelSpec("conv3d_latent", str(joint_checkpoint))
    assert context_resolution(joint, latent) == 32
    assert context_resolution(ModelSpec("static"), latent) == 32  # static keeps any size
    assert context_resolution(ModelSpec("oracle"), latent) == 32  # the oracle draws at any size
    assert context_resolution(ModelSpec("oracle"), ModelSpec("touch")) == 256
    cfg = SearchConfig(tasks_per_template=1, k=30, tau=1, tau_prime=4, batch=16, gt_samples=2)
    fold_ids = select_tasks(cfg, list(load_tasks()))[:2]
    cache = build_cache(fold_ids, 60, workers=1, work_dir=tmp_path, progress=False)
    pipeline = InProcessPipeline(joint if fwd == "dec_joint" else ModelSpec("oracle"), latent)
    runs = {}
    for size in (256, 32):
        recorded = []
        report = run_search(replace(cfg, context_resolution=size, record_frames="all"), cache,
                            pipeline, record=recorded.append, task_ids=fold_ids)
        runs[size] = report, recorded
    (full, full_rec), (small, small_rec) = runs[256], runs[32]
    assert small["attempts"] == full["attempts"]
    assert [r.score for r in small_rec] == [r.score for r in full_rec]
    assert len({r.score for r in small_rec}) > 1
    assert {r.context.shape[-1] for r in small_rec} == {32}
    for a, b in zip(small_rec, full_rec):
        np.testing.assert_array_equal(a.context, downsample(b.context, 32))
        if fwd == "oracle":
            np.testing.assert_array_equal(a.predicted, downsample(b.predicted, 32))
        else:
            np.testing.assert_array_equal(upsample(a.predicted, 256), b.predicted)
        if b.gt_frames is not None:  # the truth for FPA stays at full size
            np.testing.assert_array_equal(a.gt_frames, b.gt_frames)
    with pytest.raises(ValueError, match="resolution must divide"):
        run_search(replace(cfg, context_resolution=100), cache, pipeline, task_ids=fold_ids)


def test_the_oracle_and_an_object_model_predict_at_the_contexts_size():
    tasks = load_tasks()
    task = tasks[sorted(tasks)[0]]
    actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)
    _, full, features = simulate_many(task.task_id, actions, 3, need_features=True)
    _, small, _ = simulate_many(task.task_id, actions, 3, resolution=64)
    states = context_states(features, 3)
    np.testing.assert_array_equal(small, downsample(full, 64))
    oracle = make_forward_model("oracle")
    at_full = oracle.rollout(RolloutBatch(task, actions, full[:, :1], tau_prime=2)).frames
    at_64 = oracle.rollout(RolloutBatch(task, actions, small[:, :1], tau_prime=2)).frames
    np.testing.assert_array_equal(at_64, downsample(at_full, 64))
    # An object model draws its predictions from states at 256 px and hands them on at 64.
    model = make_forward_model("in:checkpoints/in_within_f0.pt")
    at_full = model.rollout(RolloutBatch(task, actions, full, 2, states=states)).frames
    at_64 = model.rollout(RolloutBatch(task, actions, small, 2, states=states)).frames
    assert at_full.shape[-1] == 256
    np.testing.assert_array_equal(at_64, downsample(at_full, 64))


class _StatesPipeline(InProcessPipeline):
    """The in-process pipeline, recording the states its rollouts get."""

    def __init__(self, *args):
        super().__init__(*args)
        self.simulated, self.given = [], []

    def simulate(self, task_id, actions, frames, resolution=256, to_end=False, states=False):
        out = super().simulate(task_id, actions, frames, resolution, to_end, states)
        if states:
            self.simulated.append(out[2])
        return out

    def rollout(self, task_id, actions, context, tau_prime, frames_for=None, states=None):
        self.given.append(states)
        return super().rollout(task_id, actions, context, tau_prime, frames_for, states)


@pytest.mark.parametrize("actions", ["cache", "uniform:3"])
def test_the_simulate_stage_hands_an_object_model_its_context_states(actions):
    pipeline = _StatesPipeline("in:checkpoints/in_within_f0.pt", "touch")
    assert pipeline.reads_states and not InProcessPipeline("oracle", "touch").reads_states
    tasks = load_tasks()
    task_ids = sorted(tasks)[:2]
    cfg = SearchConfig(k=12, tau=3, tau_prime=2, batch=5, fwd="in", actions=actions)
    run_search(cfg, ActionCache.load(), pipeline, task_ids=task_ids)
    # every rollout got the very states its batch's simulate call gave (stages run in threads)
    assert len(pipeline.given) == len(pipeline.simulated) > 1
    assert all(any(g is s for s in pipeline.simulated) for g in pipeline.given)
    for states in pipeline.given:  # K×τ×N×14, every row a real object (no invalid actions)
        assert states.dtype == np.float32 and states.shape[1] == 3
        assert (states[..., 4:8].sum(-1) == 1).all()
    one = np.array([[0.5, 0.9, 0.3]], np.float32)
    _, _, features = simulate_many(task_ids[0], one, 3, need_features=True, frames_only=True)
    _, _, states = pipeline.simulate(task_ids[0], one, 3, states=True)
    np.testing.assert_array_equal(states, context_states(features, 3))


def test_the_action_space_is_phyres_generator():
    """PHYRE's build_discrete_action_space: one uniform draw of 3 numbers at a time, kept when the
    ball fits inside the scene (judged here on the float32 action the graph carries)."""
    from phyre_bench.actions import action_space, mapping_reasons
    from phyre_bench.cache import ACTION_SEED, cache_actions
    rng, expected = np.random.RandomState(7), []
    while len(expected) < 300:
        action = rng.uniform(size=3).astype(np.float32)
        if mapping_reasons(action)[0] == "":
            expected.append(action)
    np.testing.assert_array_equal(action_space(300, 7), np.array(expected))
    np.testing.assert_array_equal(action_space(50, ACTION_SEED), cache_actions(50))


def _oracle_runs(cfg, tasks: int, tmp_path, modes):
    """(task ids, cache, pipeline, mode → [(report, recorded rollouts)] per run of that mode) of
    oracle + touch on the first ``tasks`` tasks, one run per entry of ``modes``."""
    fold_ids = select_tasks(cfg, list(load_tasks()))[:tasks]
    cache = build_cache(fold_ids, 60, workers=1, work_dir=tmp_path, progress=False)
    pipeline = InProcessPipeline("oracle", "touch")
    runs = {}
    for actions in modes:
        recorded = []
        report = run_search(replace(cfg, actions=actions), cache, pipeline,
                            record=recorded.append, task_ids=fold_ids)
        runs.setdefault(actions, []).append((report, recorded))
    return fold_ids, cache, pipeline, runs


def test_sampled_actions_get_their_statuses_from_the_simulator(tmp_path):
    """``uniform:42`` samples the cache's own actions, so every status the simulator gives must be
    the cache's and the attempts the same; another seed ranks other actions, and the report's
    OPTIMAL(K) and RAND come from their simulated statuses."""
    cfg = SearchConfig(tasks_per_template=1, k=40, tau=1, tau_prime=3, batch=16, gt_samples=2)
    fold_ids, cache, pipeline, runs = _oracle_runs(cfg, 3, tmp_path,
                                                   ("cache", "uniform:42", "uniform:7"))
    [(cached, cached_rec)], [(same, same_rec)] = runs["cache"], runs["uniform:42"]
    assert same["attempts"] == cached["attempts"] and same["auccess"] == cached["auccess"]
    assert [r.gt_status for r in same_rec] == [r.gt_status for r in cached_rec]
    [(other, other_rec)] = runs["uniform:7"]
    assert {tuple(r.action) for r in other_rec}.isdisjoint({tuple(r.action) for r in cached_rec})
    for rec in other_rec[:12]:
        truth = simulate_many(rec.task_id, rec.action[None], 0)[0][0]
        assert rec.gt_status == truth
    solved = {t: any(r.gt_status == 1 for r in other_rec if r.task_id == t) for t in fold_ids}
    assert other["optimal_auccess"] == pytest.approx(np.mean(list(solved.values())))
    for bad in ("uniform", "uniform:x", "random:3", "uniform:-1", "refine"):
        with pytest.raises(ValueError, match="actions must be"):
            run_search(replace(cfg, actions=bad), cache, pipeline, task_ids=fold_ids)


@pytest.mark.parametrize("actions", ["uniform:5", "refine:5"])
def test_a_resumed_sampled_run_simulates_the_statuses_of_its_finished_tasks(tmp_path, actions):
    cfg = SearchConfig(tasks_per_template=1, k=30, tau=1, tau_prime=2, batch=16, actions=actions)
    fold_ids = select_tasks(cfg, list(load_tasks()))[:3]
    cache = build_cache(fold_ids, 30, workers=1, work_dir=tmp_path, progress=False)
    pipeline = InProcessPipeline("oracle", "touch")
    finished = {}
    whole = run_sweep(cfg, cache, pipeline, (2,), task_ids=fold_ids,
                      on_task=lambda task_id, scores: finished.setdefault(task_id, scores))[2]
    resumed = run_sweep(cfg, cache, pipeline, (2,), task_ids=fold_ids,
                        done={fold_ids[0]: finished[fold_ids[0]]})[2]
    assert resumed["attempts"] == whole["attempts"]
    assert resumed["optimal_auccess"] == whole["optimal_auccess"]


def test_refine_rolls_out_as_many_actions_as_uniform_drawn_near_the_best(tmp_path):
    """refine:SEED ranks the first half of uniform:SEED, then as many valid actions as the second
    half holds, each near one of the first round's best-scored; the same budget of rollouts."""
    from search_node.search import REFINE_STEP, REFINE_TOP
    cfg = SearchConfig(tasks_per_template=1, k=60, tau=1, tau_prime=3, batch=16, gt_samples=1)
    fold_ids, _, _, runs = _oracle_runs(cfg, 4, tmp_path, ("uniform:3", "refine:3", "refine:3"))
    (uniform, uniform_rec), = runs["uniform:3"]
    (refine, refine_rec), (again, again_rec) = runs["refine:3"]
    assert [r.action.tolist() for r in refine_rec] == [r.action.tolist() for r in again_rec]
    assert refine["attempts"] == again["attempts"]
    for task_id in fold_ids:
        mine = [r for r in refine_rec if r.task_id == task_id]
        theirs = [r for r in uniform_rec if r.task_id == task_id]
        assert len(mine) == len(theirs)  # the same number of rollouts
        first = theirs[:sum(1 for r in theirs if tuple(r.action) in {tuple(m.action) for m in mine})]
        children = mine[len(first):]
        best = sorted(first, key=lambda r: -r.score)[:REFINE_TOP]
        for child in children:  # within 6 steps of some best action in every coordinate
            assert min(np.abs(child.action - b.action).max() for b in best) < 6 * REFINE_STEP
        assert all(r.gt_status == simulate_many(task_id, r.action[None], 0)[0][0]
                   for r in children[:5])


@pytest.mark.parametrize("batch", [0, -5])
def test_a_batch_of_no_actions_is_refused_before_anything_runs(batch):
    cache = ActionCache.load(SHIPPED_CACHE)
    with pytest.raises(ValueError, match="batch must be >= 1"):
        check_config(SearchConfig(batch=batch), cache, [10])
