"""The learned models' core: training data, every learner's loss, training with checkpoints and exact
resumption, and the graph backends that load checkpoints. Tiny data and models keep it fast."""
import json

import numpy as np
import pytest
import torch

from phyre_bench.batch import padded
from phyre_bench.render import downsample
from phyre_bench.taskset import load_tasks
from phyre_bench.world import simulate
from phyre_learning.dataset import TRAIN, VAL, DataConfig, build
from phyre_learning.devices import resolve_device, to_device
from phyre_learning.training import batch_tensors, make_config, train
from phyre_models import RolloutBatch, make_classifier, make_forward_model
from phyre_models.registry import learner_class, load_learner

from .conftest import TINY_DATA, TINY_JOINT, TINY_OBJECT_MODELS

TINY_MODELS = {
    "dec": {"widths": [8, 16], "decoder_hidden": 8},
    "dec_joint": TINY_JOINT,
    "conv3d_pixel": {"widths": [8, 16]},
    "dqn": {"widths": [8, 16]},
    "stn": {"widths": [8, 16], "train_steps": 2},
}


def test_training_data_is_balanced_and_matches_the_simulator(data):
    from phyre_bench.cache import ActionCache
    from phyre_bench.folds import get_fold
    from phyre_learning.dataset import spread
    train_items = data.items(TRAIN)
    cache = ActionCache.load()
    wanted = spread(list(get_fold("ball_within_template", 0, cache.task_ids).train), 6)
    kept = [t for t, s in zip(data.task_ids, data.splits) if s == TRAIN]
    # Every spread task with a solving cached action is in, 8 + 8 items each; the others are out.
    assert kept == [t for t in wanted if (cache.statuses_for(t) == 1).any()] and kept
    assert data.complete and len(train_items) == 16 * len(kept)
    assert data.labels[train_items].mean() == 0.5
    assert len(data.items(VAL)) == 2 * 12 and len(data.val_groups()) == 2
    tasks = load_tasks()
    for item in (train_items[0], train_items[-1], data.items(VAL)[3]):
        run = simulate(tasks[data.item_task(item)], data.actions[item], frames=True, features=True)
        assert (run.status == 1) == bool(data.labels[item])
        np.testing.assert_array_equal(data.frames[item], downsample(padded(run.frames, 13), 32))
        n = run.features.shape[1]
        np.testing.assert_allclose(data.states[item][:, :n], padded(run.features, 13))
        assert not data.states[item][:, n:].any()


def test_an_interrupted_build_resumes_to_the_same_data(data, data_root):
    config = DataConfig(**TINY_DATA)
    root = data_root / config.name
    done = np.load(root / "done.npy")
    done[1:4] = False  # as if the build had stopped before these tasks
    np.save(root / "done.npy", done)
    frames = np.load(root / "frames.npy", mmap_mode="r+")
    kept = np.array(frames)
    frames[data.job_rows(2)] = 0
    frames.flush()
    rebuilt = build(config, root, workers=1, progress=False)
    assert rebuilt.complete
    np.testing.assert_array_equal(np.asarray(rebuilt.frames), kept)


def test_a_built_set_starts_no_workers_and_a_build_spawns_them(data, data_root, monkeypatch):
    import phyre_bench.batch
    config = DataConfig(**TINY_DATA)
    root = data_root / config.name
    pools = []
    real = phyre_bench.batch.make_pool

    def counted(workers=None):
        pool = real(workers)
        pools.append(pool._ctx.get_start_method())
        return pool
    monkeypatch.setattr(phyre_bench.batch, "make_pool", counted)
    assert build(config, root, workers=1, progress=False).complete
    assert pools == []  # a study's training calls build again on a built set: no fork, no wait
    done = np.load(root / "done.npy")
    done[0] = False
    np.save(root / "done.npy", done)
    assert build(config, root, workers=1, progress=False).complete
    assert pools == ["spawn"]  # safe in a process whose threads may hold locks


def test_data_of_another_plan_is_never_reused(data, data_root):
    from phyre_bench.cache import ActionCache
    from phyre_learning.dataset import plan, plan_digest
    config = DataConfig(**TINY_DATA)
    other = DataConfig(**{**TINY_DATA, "seed": 1})  # other sampled actions, as after a cache change
    cache = ActionCache.load()
    assert plan_digest(plan(config, cache)) != plan_digest(plan(other, cache))
    assert plan_digest(plan(config, cache)) == plan_digest(plan(config, cache))
    with pytest.raises(ValueError, match="other tasks or actions"):
        build(other, data_root / config.name, workers=1, progress=False)


@pytest.mark.parametrize("name", sorted(TINY_MODELS))
def test_every_learner_trains_on_a_batch(name, data):
    torch.manual_seed(0)
    learner = learner_class(name)(TINY_MODELS[name], data.config)
    batch = batch_tensors(data, data.items(TRAIN)[:8])
    loss, parts = learner.loss(batch)
    assert torch.isfinite(loss) and loss.item() > 0
    loss.backward()
    grads = [p.grad for p in learner.modules().parameters() if p.grad is not None]
    assert grads and any(g.abs().sum() > 0 for g in grads)
    learner.modules().eval()
    with torch.no_grad():
        if learner.kind in ("classifier", "joint"):
            scores = learner.val_scores(batch)
            assert scores.shape == (8,) and ((scores >= 0) & (scores <= 1)).all()
        if learner.kind in ("forward", "joint"):
            predicted, truth = learner.val_rollout(batch)
            assert predicted.shape == truth.shape and predicted.dtype == torch.uint8


PREDICTORS = {name: TINY_MODELS.get(name) or TINY_OBJECT_MODELS[name]
              for name in ("dec", "dec_joint", "stn", "in", "tx")}


@pytest.mark.parametrize("name", sorted(PREDICTORS))
def test_a_longer_rollout_starts_with_the_shorter_one(name, data):
    """What lets one rollout serve a whole τ′ sweep (search.rank_task): predicted second t, and
    its latents, depend only on the seconds before it."""
    torch.manual_seed(0)
    learner = learner_class(name)(PREDICTORS[name], data.config)
    learner.modules().eval()
    tasks = load_tasks()
    task = tasks[sorted(tasks)[0]]
    actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)
    tau = 3 if learner.args["context"] == "3f" else 1
    runs = [simulate(task, a, frames=True, features=True) for a in actions]
    context = np.stack([padded(run.frames, tau) for run in runs])
    states = np.stack([padded(run.features, tau) for run in runs])  # object models read these
    long = learner.rollout(RolloutBatch(task, actions, context, 5, states=states))
    short = learner.rollout(RolloutBatch(task, actions, context, 2, states=states))
    assert long.frames.shape[1] == 5 and short.frames.shape[1] == 2
    np.testing.assert_array_equal(long.frames[:, :2], short.frames)
    if long.latents is not None:
        assert long.latents.shape[1] - short.latents.shape[1] == 3  # one per predicted second
        np.testing.assert_allclose(long.latents[:, :-3], short.latents, rtol=1e-5, atol=1e-6)


def test_the_dqn_trains_on_balanced_cached_actions_of_training_tasks(data):
    from phyre_bench.cache import ActionCache
    from phyre_bench.world import initial_frame
    learner = learner_class("dqn")(TINY_MODELS["dqn"], data.config)
    batch = learner.train_batch(data, np.random.default_rng(0), 10, data.items(TRAIN))
    assert batch["frames"].shape == (10, 1, 32, 32) and batch["labels"].tolist() == [1] * 5 + [0] * 5
    again = learner.train_batch(data, np.random.default_rng(0), 10, data.items(TRAIN))
    assert torch.equal(batch["frames"], again["frames"])  # a step's batch depends on its seed only
    cache, tasks = ActionCache.load(), load_tasks()
    train_tasks = {t for t, split in zip(data.task_ids, data.splits) if split == TRAIN}
    row = {tuple(a): i for i, a in enumerate(cache.actions)}
    for frame, action, label in zip(batch["frames"], batch["actions"].numpy(), batch["labels"]):
        # The frame is one training task's first frame with this cached action's ball …
        matching = [t for t in train_tasks if np.array_equal(
            downsample(initial_frame(tasks[t], action), 32), frame[0].numpy())]
        assert matching
        # … and the label is that task's cached status of the action.
        status = cache.statuses_for(matching[0])[row[tuple(action)]]
        assert status == (1 if label else -1)


def _config(name, steps, **kw):
    return make_config(learner_class(name), "ball_within_template", 0, steps=steps, batch=8,
                       val_every=4, checkpoint_every=4, data=TINY_DATA,
                       model_args=TINY_MODELS[name], **kw)


def _train_dqn(steps, out, data, data_root, **kw):
    return train(learner_class("dqn"), _config("dqn", steps), out, data_root / data.config.name,
                 progress=False, workers=1, **kw)


def test_training_writes_checkpoints_and_resumes_exactly(tmp_path, data, data_root):
    straight = _train_dqn(8, tmp_path / "straight", data, data_root)
    _train_dqn(8, tmp_path / "resumed", data, data_root, stop_at=3)  # as if interrupted at step 3
    resumed = _train_dqn(8, tmp_path / "resumed", data, data_root)
    with pytest.raises(ValueError, match="another config"):  # a stale run is never mixed in
        _train_dqn(9, tmp_path / "resumed", data, data_root)
    a = torch.load(straight, weights_only=True)
    b = torch.load(resumed, weights_only=True)
    assert a["step"] == b["step"] == 8
    for key in a["state_dict"]:
        torch.testing.assert_close(a["state_dict"][key], b["state_dict"][key], msg=key)
    assert "val_auccess" in a["metrics"] and a["git_revision"]
    config = json.loads((tmp_path / "straight" / "config.json").read_text())
    assert config["config"]["model"] == "dqn" and "git_revision" in config
    assert len((tmp_path / "straight" / "metrics.jsonl").read_text().splitlines()) == 2
    assert (tmp_path / "straight" / "checkpoint.pt").stat().st_size < 5e6
    # best.pt is the validated step with the highest AUCCESS.
    logged = [json.loads(line) for line in
              (tmp_path / "straight" / "metrics.jsonl").read_text().splitlines()]
    best = torch.load(tmp_path / "straight" / "best.pt", weights_only=True)
    assert best["metrics"]["val_auccess"] == max(m["val_auccess"] for m in logged)
    assert best["step"] == next(m["step"] for m in logged
                                if m["val_auccess"] == best["metrics"]["val_auccess"])


def test_a_joint_checkpoint_serves_rollouts_and_scores(joint_checkpoint):
    tasks = load_tasks()
    task = tasks[sorted(tasks)[0]]
    actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)
    context = np.stack([simulate(task, a, frames=True).frames[:1] for a in actions])
    model = make_forward_model(f"dec_joint:{joint_checkpoint}")
    result = model.rollout(RolloutBatch(task, actions, context, tau_prime=4))
    assert result.frames.shape == (2, 4, 256, 256) and result.frames.dtype == np.uint8
    assert result.latents.shape[:2] == (2, 3 + 4)
    classifier = make_classifier(f"conv3d_latent:{joint_checkpoint}")
    clip = np.concatenate([context, result.frames], axis=1)
    with_latents = classifier.score(clip, result.latents)
    assert with_latents.shape == (2,) and np.isfinite(with_latents).all()
    # Scoring is deterministic in eval mode and equals the learner's own scores.
    np.testing.assert_allclose(load_learner(joint_checkpoint).score(clip, result.latents),
                               with_latents, rtol=1e-5)


def test_checkpoints_of_the_wrong_family_or_missing_are_refused(joint_checkpoint, tmp_path):
    with pytest.raises(ValueError, match="holds a dec_joint model"):
        make_classifier(f"dqn:{joint_checkpoint}")
    with pytest.raises(ValueError, match="needs a checkpoint"):
        make_forward_model("dec_joint")
    with pytest.raises(FileNotFoundError):
        make_forward_model(f"dec:{tmp_path / 'nothing.pt'}")


def test_shipping_a_checkpoint_records_it_in_the_manifest(joint_checkpoint, tmp_path):
    from phyre_learning.checkpoints import ship
    entry = ship(joint_checkpoint.parent, "joint_tiny", tmp_path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["joint_tiny"] == entry
    assert entry["model"] == "dec_joint" and entry["resolution"] == 32 and entry["steps"] == 2
    assert make_forward_model(f"dec_joint:{tmp_path / 'joint_tiny.pt'}").name == "dec_joint"


def test_a_checkpoint_of_another_task_set_is_stale_and_never_trained_on(joint_checkpoint, tmp_path,
                                                                        data, data_root):
    # The manifest records the task set a checkpoint trained on; a run on another set is warned,
    # and a training run is never resumed in a process that reads another set's tasks.
    from dataclasses import replace

    from phyre_bench.constants import TASK_SET, TASK_SETS
    from phyre_learning.checkpoints import ship, shipped_for, stale_for
    other = next(name for name in TASK_SETS if name != TASK_SET)
    entry = ship(joint_checkpoint.parent, "joint_tiny", tmp_path)
    assert entry["task_set"] == TASK_SET
    path, manifest = tmp_path / "joint_tiny.pt", tmp_path / "manifest.json"
    assert stale_for(path, TASK_SET, manifest) is None
    assert f"trained on the {TASK_SET} task set, this run uses {other}" in stale_for(path, other,
                                                                                   manifest)
    assert stale_for(joint_checkpoint, other, manifest) is None  # not a shipped one
    # The same name trained on another set is found under NAME_SET (the demo's replaced one).
    assert shipped_for("joint_tiny", TASK_SET, tmp_path) == path
    assert shipped_for("joint_tiny", other, tmp_path) == path  # none of that set: stale, named
    ship(joint_checkpoint.parent, f"joint_tiny_{other}", tmp_path)
    entries = json.loads(manifest.read_text())
    entries[f"joint_tiny_{other}"]["task_set"] = other
    manifest.write_text(json.dumps(entries))
    assert shipped_for("joint_tiny", other, tmp_path) == tmp_path / f"joint_tiny_{other}.pt"
    assert shipped_for("joint_tiny", TASK_SET, tmp_path) == path
    with pytest.raises(ValueError, match=f"trains on the {other} task set"):
        train(learner_class("dqn"), replace(_config("dqn", 2), task_set=other), tmp_path / "run",
              data_root / data.config.name, progress=False, workers=1)


def test_an_unfinished_run_is_not_shipped(tmp_path, data, data_root):
    from phyre_learning.checkpoints import ship
    _train_dqn(8, tmp_path / "run", data, data_root, stop_at=2)
    with pytest.raises(ValueError, match="finish training first"):
        ship(tmp_path / "run", "dqn_half", tmp_path / "shipped")


def test_the_pixel_classifier_scores_prefixes_like_separate_calls(data):
    """Conv3D-Pixel shares the frame encoding between prefixes (a τ′ sweep in one call); the generic
    path scores each prefix alone, trimming latents with the frames."""
    from phyre_models.interfaces import score_each_prefix
    torch.manual_seed(0)
    learner = learner_class("conv3d_pixel")(TINY_MODELS["conv3d_pixel"], data.config)
    learner.modules().eval()
    frames = np.asarray(data.frames[:6, :8])  # 6 rollouts of 8 frames (64×64 colour codes)
    lengths = [1, 4, 8]
    shared = learner.score_prefixes(frames, None, None, lengths)
    alone = np.stack([learner.score(frames[:, :n]) for n in lengths])
    assert shared.shape == (3, 6)
    np.testing.assert_allclose(shared, alone, rtol=1e-4, atol=1e-6)

    class LastLatent:  # scores each rollout by the last latent it is given
        def score(self, frames, latents=None, actions=None):
            assert latents.shape[1] == frames.shape[1] + 2  # the trimmed latents match the frames
            return latents[:, -1, 0]
    latents = np.arange(6 * 10, dtype=np.float32).reshape(6, 10, 1)  # 2 history entries + 8
    generic = score_each_prefix(LastLatent().score, frames, latents, None, lengths)
    np.testing.assert_array_equal(generic, latents[:, [2, 5, 9], 0].T)


def test_every_shipped_checkpoint_is_served_by_the_node_backend_of_its_model():
    from phyre_learning.checkpoints import CHECKPOINT_DIR
    from phyre_models.registry import entries
    manifest = json.loads((CHECKPOINT_DIR / "manifest.json").read_text())
    assert "dec_joint_within_f0" in manifest  # what `make demo` uses
    for name, entry in manifest.items():
        path = CHECKPOINT_DIR / entry["file"]
        assert path.stat().st_size == entry["bytes"], name
        model = entries()[entry["model"]]
        for role, make in (("forward", make_forward_model), ("classifier", make_classifier)):
            if model.served_as(role):
                backend = make(f"{model.served_as(role)}:{path}")
                assert backend.version.endswith(f"step{entry['steps']}"), name


def test_the_training_device_is_chosen_and_refused_clearly(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu") == resolve_device("cpu")
    with pytest.raises(ValueError, match="no GPU"):
        resolve_device("cuda")
    with pytest.raises(ValueError, match="device 'tpu'"):
        resolve_device("tpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == torch.device("cuda")
    assert resolve_device("cuda:1") == torch.device("cuda:1")


ALL_TINY = {**TINY_MODELS, **TINY_OBJECT_MODELS}


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a GPU (the device machine)")
@pytest.mark.parametrize("name", sorted(ALL_TINY))
def test_every_learner_computes_the_same_on_the_gpu_as_on_the_cpu(name, data):
    """What `--device cuda` relies on: every tensor a model makes lives on its input's device."""
    torch.manual_seed(0)
    cpu = learner_class(name)(ALL_TINY[name], data.config)
    gpu = learner_class(name)(ALL_TINY[name], data.config)
    gpu.modules().load_state_dict(cpu.modules().state_dict())
    gpu.modules().to("cuda")
    batch = batch_tensors(data, data.items(TRAIN)[:8])
    batch["progress"] = 0.0  # object models: with input noise
    losses = []
    for learner, device in ((cpu, "cpu"), (gpu, "cuda")):
        torch.manual_seed(1)  # the same τ′, windows and noise on both
        loss, _ = learner.loss(to_device(batch, torch.device(device)))
        loss.backward()
        losses.append(loss.item())
    assert losses[1] == pytest.approx(losses[0], rel=1e-3, abs=1e-5)
    for learner in (cpu, gpu):
        learner.modules().eval()
    with torch.no_grad():
        if cpu.kind in ("classifier", "joint"):
            torch.testing.assert_close(
                gpu.val_scores(to_device(batch, torch.device("cuda"))).cpu(), cpu.val_scores(batch),
                rtol=1e-3, atol=1e-4)
        if cpu.kind in ("forward", "joint"):
            predicted, truth = gpu.val_rollout(to_device(batch, torch.device("cuda")))
            assert predicted.shape == truth.shape and predicted.device.type == "cuda"
    if name in PREDICTORS:  # serving: numpy in, numpy out, whatever the model's device
        tasks = load_tasks()
        task = tasks[sorted(tasks)[0]]
        actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.6]], np.float32)
        tau = 3 if cpu.args["context"] == "3f" else 1
        runs = [simulate(task, a, frames=True, features=True) for a in actions]
        context = np.stack([padded(run.frames, tau) for run in runs])
        states = np.stack([padded(run.features, tau) for run in runs])  # object models read these
        on_cpu, on_gpu = (learner.rollout(RolloutBatch(task, actions, context, 3, states=states))
                          for learner in (cpu, gpu))
        assert isinstance(on_gpu.frames, np.ndarray) and on_gpu.frames.shape == on_cpu.frames.shape
        assert (on_gpu.frames == on_cpu.frames).mean() > 0.99


def test_one_hot_is_torchs_one_hot_in_the_same_memory_layout():
    # The layout matters as much as the values: it picks the convolution kernels that follow.
    from phyre_learning.frames import one_hot
    codes = torch.from_numpy(np.random.default_rng(0).integers(0, 7, (2, 3, 8, 8), np.uint8))
    reference = torch.nn.functional.one_hot(codes.long(), 7).movedim(-1, -3).float()
    out = one_hot(codes)
    assert torch.equal(out, reference) and out.stride() == reference.stride()
    assert out.dtype == torch.float32
    with pytest.raises(ValueError, match="colour code 7"):
        one_hot(torch.full((4, 4), 7, dtype=torch.uint8))
