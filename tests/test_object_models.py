"""The object-based models: IN and Tx forward models, the Tx-Cls classifier, and the renderer that
turns object states into frames. Tiny data (conftest's) and tiny models keep it fast."""
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from phyre_bench.batch import context_states, padded, simulate_many
from phyre_bench.cache import ActionCache
from phyre_bench.constants import DEFAULT_STRIDE, INVALID, SOLVED, TAU_PRIME_SWEEP
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate
from phyre_learning.dataset import TRAIN
from phyre_learning.training import batch_tensors, make_config, train
from phyre_models import RolloutBatch, make_classifier, make_forward_model
from phyre_models.learned.object_render import (
    red_ball_radius,
    render_feature_states,
    render_states,
    render_task_states,
    task_objects,
)
from phyre_models.learned.object_states import (
    NOISE_STD,
    add_state_noise,
    history_from_states,
    noise_share,
    object_masks,
    state_history,
    state_history_and_future,
    training_windows,
    trim_objects,
)
from phyre_models.registry import learner_class, load_learner

from .blocking import BLOCKER
from .conftest import TINY_DATA, TINY_OBJECT_MODELS, first_task

ACTIONS = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)


def _learner(name, data, **args):
    torch.manual_seed(0)
    return learner_class(name)({**TINY_OBJECT_MODELS[name], **args}, data.config)


def _batch(data, count=16):
    items = data.items(TRAIN)
    return batch_tensors(data, items[np.linspace(0, len(items) - 1, count).astype(int)])


@pytest.mark.parametrize("name", sorted(TINY_OBJECT_MODELS))
def test_each_loss_is_finite_and_back_propagates(name, tiny_data):
    learner = _learner(name, tiny_data)
    batch = _batch(tiny_data)
    batch["progress"] = 0.0  # noise on
    loss, parts = learner.loss(batch)
    assert torch.isfinite(loss) and loss.item() > 0
    loss.backward()
    grads = [p.grad for p in learner.modules().parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0
    learner.modules().eval()
    with torch.no_grad():
        if learner.kind == "classifier":
            scores = learner.val_scores(batch)
            assert scores.shape == (16,) and ((scores >= 0) & (scores <= 1)).all()
        else:
            predicted, truth = learner.val_rollout(batch)
            assert predicted.shape == truth.shape == (16, 10, 32, 32)
            assert predicted.dtype == truth.dtype == torch.uint8


def test_the_noise_schedule_and_where_noise_goes():
    assert noise_share(0.0) == noise_share(0.024) == 0.2
    assert noise_share(0.075) == pytest.approx(0.1)
    assert noise_share(0.125) == noise_share(0.5) == 0.0
    # 1000 clips of one dynamic ball and one static bar, and a padding row.
    ball = np.zeros(14, np.float32)
    ball[[0, 1, 2, 3, 4, 8]] = 0.5, 0.5, 0.25, 0.1, 1, 1  # red ball
    bar = np.zeros(14, np.float32)
    bar[[0, 1, 3, 5, 13]] = 0.5, 0.1, 0.5, 1, 1  # black bar
    history = torch.from_numpy(np.stack([ball, bar, np.zeros(14, np.float32)]))
    history = history.expand(1000, 3, 3, 14).contiguous()
    torch.manual_seed(0)
    noisy = add_state_noise(history, progress=0.0)
    changed = (noisy != history).any(-1)  # B×3×N
    assert not changed[:, :, 1:].any()  # static and padding rows untouched
    assert (noisy[..., 3:] == history[..., 3:]).all()  # only x, y, θ
    share = changed[:, :, 0].any(1).float().mean().item()
    assert 0.15 < share < 0.25
    shift = (noisy - history)[changed[:, :, 0].any(1)][:, :, 0, :2]
    assert shift.std().item() == pytest.approx(NOISE_STD, rel=0.15)
    assert torch.equal(add_state_noise(history, progress=0.2), history)


def test_clips_windows_and_one_frame_histories(tiny_data):
    states = trim_objects(*(_batch(tiny_data, 4)[k] for k in ("states", "num_objects")))
    history, future = state_history_and_future(states, "3f", 10)
    assert torch.equal(history, states[:, :3]) and torch.equal(future, states[:, 3:13])
    history, future = state_history_and_future(states, "1f", 5)
    assert torch.equal(history, states[:, :1].expand(-1, 3, -1, -1))
    assert torch.equal(future, states[:, 1:6])
    torch.manual_seed(0)
    window, target = training_windows(states, "3f")
    for b in range(4):  # each window is 4 consecutive states of its own clip
        start = next(s for s in range(10) if torch.equal(states[b, s:s + 3], window[b]))
        assert torch.equal(states[b, start + 3], target[b])


@pytest.mark.parametrize("name", ["in", "tx"])
def test_static_objects_never_move_and_states_stay_in_range(name, tiny_data):
    learner = _learner(name, tiny_data)
    for p in learner.modules().parameters():  # large random weights: large predicted motions
        torch.nn.init.normal_(p, std=1.0)
    states = trim_objects(*(_batch(tiny_data)[k] for k in ("states", "num_objects")))
    history = states[:, :3]
    predicted = torch.from_numpy(learner.predict_states(history.numpy(), 6))
    last = history[:, -1:].expand(-1, 6, -1, -1)  # B×6×N×14
    valid, dynamic = object_masks(history[:, -1])
    moving = dynamic[:, None].expand(-1, 6, -1)
    assert torch.equal(predicted[~moving], last[~moving])  # static (and padding) rows stay put
    assert not predicted[~valid[:, None].expand(-1, 6, -1)].any()  # padding stays padding
    moved = predicted[moving]
    assert (moved[:, :3] >= 0).all() and (moved[:, :2] <= 1).all() and (moved[:, 2] < 1).all()
    assert (moved[:, :3] != last[moving][:, :3]).any()  # dynamic objects do move
    assert torch.equal(predicted[..., 3:], last[..., 3:])  # size, shape and colour are copied


def assert_same_but_knife_edges(rendered, frames):
    """Rendered states draw the simulator's frames, except where a pixel's centre lies on an
    object's edge: states are float32, so a position such as 00000:000's green ball at x = 89.6
    (0.35 of the scene) moves by ~1e-6 px, enough to flip a pixel at distance exactly r. So at
    most a few pixels per frame may differ, and each must border the colour it should have had."""
    assert rendered.shape == frames.shape
    for t, k, j in np.argwhere(rendered != frames):
        window = rendered[t, max(k - 1, 0):k + 2, max(j - 1, 0):j + 2]
        assert (window == frames[t, k, j]).any(), f"frame {t} pixel ({k}, {j}) is off an edge"
    per_frame = (rendered != frames).reshape(len(frames), -1).sum(1)
    assert per_frame.max(initial=0) <= 2, per_frame


# Templates whose scenes hold balls only (00000), a dynamic jar and bar (00003), a static jar
# (00008) and static balls (00012); each test takes the template's first task.
TEMPLATES = ("00000", "00003", "00008", "00012")


@pytest.mark.parametrize("template", TEMPLATES)
def test_rendering_the_simulators_own_states_reproduces_its_frames(template):
    task_id = first_task(template)
    task = load_tasks()[task_id]
    action = _valid_actions(task_id, 1)[0]
    run = simulate(task, action, frames=True, features=True, max_steps=6 * 60 + 1)
    assert run.frames is not None, "the test action must be valid"
    assert_same_but_knife_edges(render_task_states(task, action, run.features), run.frames)
    assert_same_but_knife_edges(render_feature_states(run.features), run.frames)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory, tiny_data, tiny_data_root):
    out = {}
    for name in TINY_OBJECT_MODELS:
        config = make_config(learner_class(name), "ball_within_template", 0, steps=2, batch=8, val_every=2,
                             checkpoint_every=2, data=TINY_DATA,
                             model_args=TINY_OBJECT_MODELS[name])
        out[name] = train(learner_class(config.model), config, tmp_path_factory.mktemp(name),
                          tiny_data_root / tiny_data.config.name, progress=False, workers=1)
    return out


def test_checkpoints_record_validation_metrics(checkpoints):
    for name, metric in (("in", "val_fpa"), ("tx", "val_fpa"), ("tx_cls", "val_auccess")):
        metrics = load_learner(checkpoints[name]).checkpoint["metrics"]
        assert 0 <= metrics[metric] <= 1 and np.isfinite(metrics["loss"])


def _context(task_id, actions, tau=3, to_end=False):
    """→ (statuses, K×τ context frames, K×τ×N×14 states), as the search's simulate stage gets
    them (``InProcessPipeline.simulate(..., states=True)``)."""
    statuses, frames, features = simulate_many(task_id, actions, tau, need_features=True,
                                               frames_only=not to_end)
    return statuses, frames, context_states(features, tau, len(load_tasks()[task_id].objects) + 1)


@pytest.mark.parametrize("name", ["in", "tx"])
def test_object_checkpoints_serve_rendered_rollouts_that_tx_cls_scores(name, checkpoints):
    task_id = first_task("00003")
    task = load_tasks()[task_id]
    actions = _valid_actions(task_id, 2)
    _, context, states = _context(task_id, actions)
    model = make_forward_model(f"{name}:{checkpoints[name]}")
    assert model.reads_states
    with pytest.raises(ValueError, match="carries none"):
        model.rollout(RolloutBatch(task, actions, context, tau_prime=4))
    result = model.rollout(RolloutBatch(task, actions, context, tau_prime=4, states=states))
    assert result.frames.shape == (2, 4, 256, 256) and result.frames.dtype == np.uint8
    n = len(task.objects) + 1
    assert result.latents.shape == (2, 3 + 4, n, 14) and result.latents.dtype == np.float32
    for k, action in enumerate(actions):  # the history is the simulator's own states
        true = simulate(task, action, features=True, max_steps=121).features
        np.testing.assert_array_equal(result.latents[k, :3], true)
        assert_same_but_knife_edges(render_task_states(task, action, result.latents[k, :3]),
                                    context[k])
    classifier = make_classifier(f"tx_cls:{checkpoints['tx_cls']}")
    clip = np.concatenate([context, result.frames], axis=1)
    scores = classifier.score(clip, result.latents)
    assert scores.shape == (2,) and np.isfinite(scores).all()
    np.testing.assert_allclose(load_learner(checkpoints["tx_cls"]).score(clip, result.latents),
                               scores, rtol=1e-5)
    with pytest.raises(NotImplementedError, match="gives no scores"):
        model.learner.score(clip)


def test_tx_cls_refuses_frames_without_state_latents(checkpoints):
    classifier = make_classifier(f"tx_cls:{checkpoints['tx_cls']}")
    frames = np.zeros((2, 5, 256, 256), np.uint8)
    with pytest.raises(ValueError, match="object forward model"):
        classifier.score(frames)
    with pytest.raises(ValueError, match="object-state latents"):
        classifier.score(frames, np.zeros((2, 5, 8, 4, 4), np.float32))  # Dec-like feature maps
    with pytest.raises(ValueError, match="one-hot"):
        classifier.score(frames, np.full((2, 5, 3, 14), 0.5, np.float32))


def test_tx_cls_draws_a_rollout_length_per_batch(tiny_data):
    learner = _learner("tx_cls", tiny_data, tau_prime=-1)
    batch = _batch(tiny_data, 4)
    drawn = set()
    for seed in range(12):
        torch.manual_seed(seed)
        drawn.add(learner.loss(batch)[1]["tau_prime"])
    assert drawn <= set(TAU_PRIME_SWEEP) and len(drawn) > 2


def test_grouping_clips_by_token_count_changes_nothing(tiny_data):
    learner = _learner("tx_cls", tiny_data)
    learner.modules().eval()
    states = trim_objects(*(_batch(tiny_data, 40)[k] for k in ("states", "num_objects")))
    with torch.no_grad():
        grouped = learner.net(states)
        whole = learner.net._logits(states)
    torch.testing.assert_close(grouped, whole, rtol=1e-4, atol=1e-5)


# --- rollouts from the context's object states (what the messages carry) -----------------------
def _history_by_resimulating(task, actions, context):
    """How the object models built their history before the states came with the context: each
    action's first history seconds simulated again (the reference the states must match)."""
    seconds = 3 if context == "3f" else 1
    runs = []
    for action in actions:
        run = simulate(task, action, features=True, max_steps=(seconds - 1) * DEFAULT_STRIDE + 1)
        assert run.features is not None
        runs.append(padded(run.features, seconds))
    return state_history(torch.from_numpy(np.stack(runs)), context).numpy()


def _valid_actions(task_id, count, status=None):
    cache = ActionCache.load()
    statuses = cache.statuses_for(task_id)
    chosen = np.flatnonzero(statuses != INVALID if status is None else statuses == status)
    return cache.actions[chosen[:count]]


@pytest.mark.parametrize("template", TEMPLATES + ("00020",))
@pytest.mark.parametrize("context", ["1f", "3f"])
def test_the_context_states_give_the_history_resimulating_gave(template, context):
    """Bit for bit, for contexts that stop after their last second and for runs that go on to
    their end (sampled actions), for solving runs too."""
    task_id = first_task(template)
    task = load_tasks()[task_id]
    actions = np.concatenate([_valid_actions(task_id, 6), _valid_actions(task_id, 2, SOLVED)])
    expected = _history_by_resimulating(task, actions, context)
    for to_end in (False, True):
        _, _, states = _context(task_id, actions, to_end=to_end)
        assert states.dtype == np.float32 and states.shape[:2] == (len(actions), 3)
        np.testing.assert_array_equal(history_from_states(states, context), expected)


def test_context_states_of_runs_solved_early_are_padded_like_the_frames():
    task_id = first_task("00000")
    actions = _valid_actions(task_id, 3, SOLVED)
    statuses, frames, features = simulate_many(task_id, actions, 0, need_features=True)
    assert (statuses == SOLVED).all()
    tau = max(len(f) for f in features) + 2  # past the end of every run
    _, context, states = _context(task_id, actions, tau=tau, to_end=True)
    task = load_tasks()[task_id]
    for k, action in enumerate(actions):
        run = features[k]
        np.testing.assert_array_equal(states[k, :len(run)], run)
        np.testing.assert_array_equal(states[k, len(run):], np.repeat(run[-1:], tau - len(run), 0))
        assert_same_but_knife_edges(render_task_states(task, action, states[k]), context[k])
    for context_mode in ("1f", "3f"):
        np.testing.assert_array_equal(history_from_states(states, context_mode),
                                      _history_by_resimulating(task, actions, context_mode))


def test_rollout_batches_check_their_states():
    context = np.zeros((2, 3, 8, 8), np.uint8)
    RolloutBatch(None, ACTIONS, context, 2, states=np.zeros((2, 3, 4, 14)))
    for shape in [(2, 2, 4, 14), (1, 3, 4, 14), (2, 3, 4, 13), (2, 3, 0, 14), (2, 3, 14)]:
        with pytest.raises(ValueError, match="states must be"):
            RolloutBatch(None, ACTIONS, context, 2, states=np.zeros(shape))


@pytest.mark.parametrize("name", ["in", "tx"])
def test_rollouts_from_given_states_are_the_rollouts_from_the_task(name, checkpoints):
    """What a rollout gave when it re-simulated its history and drew with the task's geometry:
    the same latents, and the same frames (drawn from the state rows now)."""
    model = make_forward_model(f"{name}:{checkpoints[name]}")
    for task_id in (first_task(t) for t in ("00003", "00008", "00012", "00017")):
        task = load_tasks()[task_id]
        actions = _valid_actions(task_id, 6)
        _, context, states = _context(task_id, actions)
        result = model.rollout(RolloutBatch(task, actions, context, 5, np.array([4, 1]), states))
        history = _history_by_resimulating(task, actions, model.learner.context)
        predicted = model.learner.predict_states(history, 5)
        np.testing.assert_array_equal(result.latents, np.concatenate([history, predicted], 1))
        by_task = [render_states(task_objects(task, red_ball_radius(task, actions[i])),
                                 predicted[i]) for i in (4, 1)]
        np.testing.assert_array_equal(result.frames, np.stack(by_task))
        # and the task itself is not read
        alone = model.rollout(RolloutBatch(None, actions, context, 5, np.array([4, 1]), states))
        np.testing.assert_array_equal(alone.frames, result.frames)




def test_object_models_serve_from_states_without_the_simulator_or_the_task_set(tmp_path,
                                                                                 checkpoints):
    """A forward-model process that cannot import the simulator or the task set loads IN and Tx
    from their checkpoints (through the registry, every backend module imported) and rolls out
    from the states a request carries, with the same result as here."""
    task_id = first_task("00003")
    actions = _valid_actions(task_id, 4)
    _, context, states = _context(task_id, actions)
    np.savez(tmp_path / "batch.npz", actions=actions, context=context, states=states)
    script = BLOCKER + textwrap.dedent(f"""
        import json
        import numpy as np
        from phyre_models import RolloutBatch, make_forward_model
        from phyre_models.registry import names

        names("forward")  # every model module imported
        data = np.load({str(tmp_path / "batch.npz")!r})
        for name, path in json.loads({json.dumps(json.dumps({n: str(checkpoints[n])
                                                             for n in ("in", "tx")}))}).items():
            model = make_forward_model(f"{{name}}:{{path}}")
            result = model.rollout(RolloutBatch(None, data["actions"], data["context"], 3,
                                                states=data["states"]))
            np.savez({str(tmp_path)!r} + f"/{{name}}.npz", frames=result.frames,
                     latents=result.latents)
        for blocked in ("phyre_sim_node", "phyre_bench.world", "phyre_bench.taskset"):
            assert blocked not in sys.modules, blocked
        try:
            import phyre_bench.world  # noqa: F401
        except ImportError:
            print("blocked")
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == "blocked"  # the blocker was in place
    for name in ("in", "tx"):
        model = make_forward_model(f"{name}:{checkpoints[name]}")
        here = model.rollout(RolloutBatch(load_tasks()[task_id], actions, context, 3,
                                          states=states))
        there = np.load(tmp_path / f"{name}.npz")
        np.testing.assert_array_equal(there["frames"], here.frames)
        np.testing.assert_array_equal(there["latents"], here.latents)
