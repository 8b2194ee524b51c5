"""Training of every learned model (forward models and classifiers alike), with checkpoints.

A model family provides a *learner* (``Learner`` below): it owns the torch modules, computes the
training loss on a batch of the shared training data (``dataset.py``), scores validation actions from
their context frames alone (so validation AUCCESS measures the whole agent), and, once trained,
serves the graph (``rollout`` for forward models, ``score`` for classifiers).

``train`` runs one configuration: balanced batches drawn from the training items, periodic
validation AUCCESS on dev tasks, a checkpoint every ``checkpoint_every`` steps, and exact resumption
after an interrupt (batches and noise depend only on the seed and the step). A run directory holds

* ``checkpoint.pt``: weights, the full config, the git revision and the metrics of the last step
  (what the nodes load, always with ``torch.load(..., weights_only=True)``);
* ``best.pt``: the same for the step with the best validation score (AUCCESS for classifiers and
  joint models, FPA for forward models): model selection on dev tasks, never on test tasks;
* ``resume.pt``: the optimiser state (not needed to use the model);
* ``config.json`` and ``metrics.jsonl``: the same config and every logged metric, for people.
"""
from __future__ import annotations

import importlib
import json
import math
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from search_node import agents
from search_node.evaluate import git_revision
from search_node.fpa import fpa
from search_node.metrics import NOT_SOLVED, SOLVED, auccess

from .dataset import TRAIN, DataConfig, TrainingData, build
from .devices import module_device, resolve_device, to_device, to_numpy

CHECKPOINT_FORMAT = 1

# name → "module:Class"; imported on use, so the node packages import no torch until they need it.
LEARNERS = {
    "dec": "fwd_model_node.dec:DecLearner",
    "dec_joint": "fwd_model_node.dec:DecJointLearner",
    "stn": "fwd_model_node.stn:STNLearner",
    "in": "fwd_model_node.interaction_net:INLearner",
    "tx": "fwd_model_node.transformer:TxLearner",
    "conv3d_pixel": "classifier_node.conv3d:Conv3DPixelLearner",
    "dqn": "classifier_node.dqn:DQNLearner",
    "tx_cls": "classifier_node.tx_cls:TxClsLearner",
}


class Learner(Protocol):
    name: str
    kind: str  # "forward" (serves rollout), "classifier" (serves score) or "joint" (both)
    version: str
    PRESETS: dict  # preset name → {"train": TrainConfig overrides, "model": model arguments}

    def __init__(self, model_args: dict, data: DataConfig): ...

    def modules(self) -> torch.nn.Module: ...

    def loss(self, batch: dict) -> tuple[torch.Tensor, dict]:
        """A training batch (see ``batch_tensors``) → (loss, named parts for the log)."""

    # optional: a learner with ``train_batch(data, rng, size) -> batch`` draws its own training
    # batches instead of the shared set's items (the DQN samples the whole action cache)

    # classifiers and joint models
    def val_scores(self, batch: dict) -> torch.Tensor:
        """Validation items → scores, from what the agent sees (context frames, actions)."""

    def score(self, frames: np.ndarray, latents=None, actions=None) -> np.ndarray:
        """K×T×256×256 frames (context + rollout), optional latents and actions → K scores."""

    # forward and joint models
    def val_rollout(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Validation items → (predicted, true) future frames at the model's resolution."""

    def rollout(self, context: np.ndarray, tau_prime: int) -> tuple[np.ndarray, np.ndarray | None]:
        """K×τ×256×256 context frames → (K×τ′×256×256 predicted frames, latents or None)."""


@dataclass
class TrainConfig:
    model: str
    setup: str = "ball_within_template"
    fold: int = 0
    preset: str = "cpu"
    steps: int = 2000
    batch: int = 32
    optimizer: str = "adam"  # or "sgd" (momentum 0.9)
    lr: float = 1e-3
    weight_decay: float = 0.0
    val_every: int = 250
    checkpoint_every: int = 100
    val_batch: int = 100
    seed: int = 0
    data: dict = field(default_factory=dict)  # DataConfig fields beyond setup and fold
    model_args: dict = field(default_factory=dict)

    def data_config(self) -> DataConfig:
        return DataConfig(setup=self.setup, fold=self.fold, **self.data)


def learner_class(name: str):
    if name not in LEARNERS:
        raise ValueError(f"unknown model {name!r}; trainable: {', '.join(sorted(LEARNERS))}")
    module, _, cls = LEARNERS[name].partition(":")
    return getattr(importlib.import_module(module), cls)


def make_config(name: str, setup: str, fold: int, preset: str = "cpu", **overrides) -> TrainConfig:
    """The preset of ``name`` with ``overrides`` (TrainConfig fields; dicts are merged)."""
    presets = learner_class(name).PRESETS
    if preset not in presets:
        raise ValueError(f"{name} has presets {', '.join(presets)}, not {preset!r}")
    base = presets[preset]
    config = TrainConfig(model=name, setup=setup, fold=fold, preset=preset, **base.get("train", {}),
                         model_args=dict(base.get("model", {})))
    known = {f.name for f in fields(TrainConfig)}
    for key, value in overrides.items():
        if key not in known:
            raise ValueError(f"unknown training setting {key!r}")
        if isinstance(value, dict):
            value = {**getattr(config, key), **value}
        config = replace(config, **{key: value})
    return config


def training_batch(learner, data: TrainingData, rng, size: int, items: np.ndarray) -> dict:
    """A training batch of ``size`` items drawn from ``items``, or the learner's own kind of batch
    (``train_batch``: the DQN samples the whole action cache)."""
    if hasattr(learner, "train_batch"):
        return learner.train_batch(data, rng, size)
    return batch_tensors(data, rng.choice(items, size, replace=False))


def batch_tensors(data: TrainingData, items: np.ndarray,
                  device: torch.device = torch.device("cpu")) -> dict:
    items = np.sort(items)  # memory-mapped reads in file order
    return to_device({
        "frames": torch.from_numpy(np.asarray(data.frames[items])),
        "states": torch.from_numpy(np.asarray(data.states[items])),
        "num_objects": torch.from_numpy(data.num_objects[data.job_of_item[items]].astype(np.int64)),
        "actions": torch.from_numpy(data.actions[items]),
        "labels": torch.from_numpy(data.labels[items].astype(np.float32))}, device)


FPA_ITEMS_PER_TASK = 4


@torch.no_grad()
def validate(learner, data: TrainingData, batch: int = 100) -> dict:
    """Validation AUCCESS (classifiers) and FPA over the rollout (forward models)."""
    module = learner.modules()
    module.eval()
    device = module_device(module)
    metrics = {}
    if learner.kind in ("classifier", "joint"):
        metrics["val_auccess"] = validation_auccess(learner, data, batch, device)
    if learner.kind in ("forward", "joint"):
        items = np.concatenate([g[:FPA_ITEMS_PER_TASK] for g in data.val_groups()])
        per_frame = [fpa(*(to_numpy(t) for t in
                           learner.val_rollout(batch_tensors(data, chunk, device))))
                     for chunk in np.array_split(items, max(1, len(items) // batch))]
        scores = np.concatenate(per_frame) if per_frame else np.zeros(0)
        if scores.size:  # a joint model trained at τ′ = 0 predicts nothing to compare
            metrics["val_fpa"] = float(scores.mean())
    module.train()
    return metrics


def validation_auccess(learner, data: TrainingData, batch: int = 100,
                       device: torch.device = torch.device("cpu")) -> float:
    """AUCCESS over the validation tasks, ranking each task's valid cached actions by score."""
    lists = []
    for group in data.val_groups():
        scores = to_numpy(torch.cat([
            learner.val_scores(batch_tensors(data, group[i:i + batch], device))
            for i in range(0, len(group), batch)]))
        statuses = np.where(data.labels[group] == 1, SOLVED, NOT_SOLVED)
        lists.append(agents.attempts_in_order(statuses, agents.ranked(scores)))
    return auccess(lists)


def _optimizer(config: TrainConfig, params):
    if config.optimizer == "adam":
        return torch.optim.Adam(params, lr=config.lr, weight_decay=config.weight_decay)
    if config.optimizer == "sgd":
        return torch.optim.SGD(params, lr=config.lr, momentum=0.9, weight_decay=config.weight_decay)
    raise ValueError(f"unknown optimizer {config.optimizer!r}")


def _cosine(config: TrainConfig, step: int) -> float:
    return 0.5 * (1 + math.cos(math.pi * step / max(config.steps, 1)))


def _save(path: Path, payload: dict) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)  # atomic: a crash never leaves a broken checkpoint


def selection_score(metrics: dict) -> float:
    """What ``best.pt`` maximises: validation AUCCESS where there is one, else FPA."""
    return metrics.get("val_auccess", metrics.get("val_fpa", -math.inf))


def _is_best(path: Path, metrics: dict) -> bool:
    if not path.exists():
        return True
    best = torch.load(path, map_location="cpu", weights_only=True)["metrics"]
    return selection_score(metrics) > selection_score(best)


def load_checkpoint(path: Path | str) -> dict:
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a phyre-ros checkpoint (format {payload.get('format')})")
    return payload


def load_learner(path: Path | str, device: str = "cpu"):
    """A trained learner, in eval mode on ``device``, from a checkpoint file or run directory."""
    payload = load_checkpoint(path)
    config = TrainConfig(**payload["config"])
    learner = learner_class(config.model)(config.model_args, config.data_config())
    learner.modules().load_state_dict(payload["state_dict"])
    learner.modules().to(resolve_device(device)).eval()
    learner.checkpoint = payload
    return learner


def load_backend(name: str, checkpoint: str | None, model: str):
    """A node backend's learner: ``name`` (as the user wrote it) reads ``model`` checkpoints.

    → (learner, version string naming its step)."""
    if not checkpoint:
        raise ValueError(f"{name} needs a checkpoint: {name}:PATH (a file or run directory written "
                         f"by `phyre-ros train`)")
    learner = load_learner(checkpoint)
    if learner.name != model:
        raise ValueError(f"{checkpoint} holds a {learner.name} model; {name} reads {model} "
                         f"checkpoints")
    return learner, f"{learner.version}-step{learner.checkpoint['step']}"


def train(config: TrainConfig, out: Path | str, data_root: Path | None = None,
          progress: bool = True, workers: int | None = None, stop_at: int | None = None,
          device: str = "auto") -> Path:
    """Train (or resume) ``config`` into ``out``; returns the checkpoint path.

    ``stop_at``: checkpoint and return after that step, to go on later (chunked training).
    ``device``: where to train ("auto": a GPU if there is one); not part of the config, so a run
    can resume on another device."""
    from tqdm import tqdm

    device = resolve_device(device)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(
        {"config": asdict(config), "git_revision": git_revision(), "device": str(device)},
        indent=1))
    data = build(config.data_config(), data_root, workers=workers, progress=progress)
    torch.manual_seed(config.seed)
    learner = learner_class(config.model)(config.model_args, config.data_config())
    module = learner.modules().to(device)
    optimizer = _optimizer(config, module.parameters())
    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: _cosine(config, s))
    start, metrics = 0, {}
    if (out / "resume.pt").exists():
        state = torch.load(out / "resume.pt", map_location="cpu", weights_only=True)
        if json.loads(state.get("config", "null")) != json.loads(json.dumps(asdict(config))):
            raise ValueError(f"{out} holds a run with another config; resume it with that config, "
                             f"or train into a new directory")
        module.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        schedule.load_state_dict(state["schedule"])
        start, metrics = state["step"], json.loads(state["metrics"])
    train_items = data.items(TRAIN)
    log = (out / "metrics.jsonl").open("a")

    def payload(step: int) -> dict:
        return {"format": CHECKPOINT_FORMAT, "model": config.model, "config": asdict(config),
                "git_revision": git_revision(), "step": step, "metrics": metrics,
                "state_dict": module.state_dict()}

    def checkpoint(step: int) -> None:
        _save(out / "checkpoint.pt", payload(step))
        _save(out / "resume.pt", {"state_dict": module.state_dict(), "step": step,
                                  "config": json.dumps(asdict(config)),
                                  "optimizer": optimizer.state_dict(),
                                  "schedule": schedule.state_dict(),
                                  "metrics": json.dumps(metrics)})

    bar = tqdm(range(start, config.steps), initial=start, total=config.steps, unit="step",
               desc=f"train {config.model}", disable=not progress)
    module.train()
    began = time.perf_counter()
    for step in bar:
        rng = np.random.default_rng([config.seed, step])  # a step's batch depends only on the step
        torch.manual_seed(config.seed * 1_000_003 + step)
        batch = to_device(training_batch(learner, data, rng, config.batch, train_items), device)
        batch["progress"] = step / config.steps  # for schedules inside a loss (object-model noise)
        loss, parts = learner.loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
        bar.set_postfix(loss=f"{loss.item():.3f}")
        done = step + 1
        if done % config.val_every == 0 or done == config.steps:
            metrics = {"step": done, "loss": loss.item(), **{k: float(v) for k, v in parts.items()},
                       "samples_per_s": (done - start) * config.batch /
                       (time.perf_counter() - began),
                       **validate(learner, data, config.val_batch)}
            log.write(json.dumps(metrics) + "\n")
            log.flush()
            shown = ", ".join(f"{k} {100 * metrics[k]:.1f}" for k in ("val_auccess", "val_fpa")
                              if k in metrics)
            bar.write(f"step {done}: loss {loss.item():.4f}, {shown}")
            if _is_best(out / "best.pt", metrics):
                _save(out / "best.pt", payload(done))
        if done % config.checkpoint_every == 0 or done in (config.steps, stop_at):
            checkpoint(done)
        if done == stop_at:
            break
    log.close()
    if start >= config.steps and not (out / "checkpoint.pt").exists():
        checkpoint(start)
    return out / "checkpoint.pt"
