"""Training of every learned model (forward models and classifiers alike), with checkpoints.

A model family provides a *learner* (``phyre_models/learned/learner.py``): it owns the torch modules,
computes the training loss on a batch of the shared training data (``dataset.py``), scores validation
actions from their context frames alone (so validation AUCCESS measures the whole agent), and, once
trained, serves the graph. The train loop is handed the learner's class, so it knows no model by name
(the registry, ``phyre_models/registry.py``, does).

``train`` runs one configuration: balanced batches drawn from the training items, periodic
validation AUCCESS on dev tasks, a checkpoint every ``checkpoint_every`` steps, and exact resumption
after an interrupt (batches and noise depend only on the seed and the step). A run directory holds

* ``checkpoint.pt``: weights, the full config, the git revision and the metrics of the last step
  (what the nodes load, always with ``torch.load(..., weights_only=True)``; ``checkpoints.py``);
* ``best.pt``: the same for the step with the best validation score (AUCCESS for classifiers and
  joint models, FPA for forward models): model selection on dev tasks, never on test tasks;
* ``resume.pt``: the optimiser state (not needed to use the model);
* ``config.json`` and ``metrics.jsonl``: the same config and every logged metric, for people.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch

from phyre_bench import agents
from phyre_bench.constants import TASK_SET
from phyre_bench.fpa import fpa
from phyre_bench.metrics import NOT_SOLVED, SOLVED, auccess
from phyre_bench.revision import git_revision

from .checkpoints import CHECKPOINT_FORMAT, FIRST_TASK_SET, save_atomic
from .dataset import TRAIN, DataConfig, TrainingData, build
from .devices import module_device, resolve_device, to_device, to_numpy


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
    # The task set whose tasks and cache it trains on (make_config: the process's); a config
    # stored without one is from before task sets had names.
    task_set: str = FIRST_TASK_SET

    def data_config(self) -> DataConfig:
        return DataConfig(setup=self.setup, fold=self.fold, **self.data)


def make_config(learner: type, setup: str, fold: int, preset: str = "cpu",
                **overrides) -> TrainConfig:
    """The ``preset`` of a learner class with ``overrides`` (TrainConfig fields; dicts are
    merged)."""
    presets = learner.PRESETS
    if preset not in presets:
        raise ValueError(f"{learner.name} has presets {', '.join(presets)}, not {preset!r}")
    base = presets[preset]
    config = TrainConfig(model=learner.name, setup=setup, fold=fold, preset=preset, **base.get("train", {}),
                         model_args=dict(base.get("model", {})), task_set=TASK_SET)
    known = {f.name for f in fields(TrainConfig)}
    for key, value in overrides.items():
        if key not in known:
            raise ValueError(f"unknown training setting {key!r}")
        if isinstance(value, dict):
            value = {**getattr(config, key), **value}
        config = replace(config, **{key: value})
    return config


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


def selection_score(metrics: dict) -> float:
    """What ``best.pt`` maximises: validation AUCCESS where there is one, else FPA."""
    return metrics.get("val_auccess", metrics.get("val_fpa", -math.inf))


def _is_best(path: Path, metrics: dict) -> bool:
    if not path.exists():
        return True
    best = torch.load(path, map_location="cpu", weights_only=True)["metrics"]
    return selection_score(metrics) > selection_score(best)


def train(learner_class: type, config: TrainConfig, out: Path | str, data_root: Path | None = None,
          progress: bool = True, workers: int | None = None, stop_at: int | None = None,
          device: str = "auto") -> Path:
    """Train (or resume) ``config`` of ``learner_class`` into ``out``; returns the checkpoint path.

    ``stop_at``: checkpoint and return after that step, to go on later (chunked training).
    ``device``: where to train ("auto": a GPU if there is one); not part of the config, so a run
    can resume on another device."""
    from tqdm import tqdm

    if config.task_set != TASK_SET:  # its tasks and cache are another set's than this process reads
        raise ValueError(f"{out} trains on the {config.task_set} task set; run it with "
                         f"`phyre-ros --task-set {config.task_set} train …`")
    device = resolve_device(device)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(
        {"config": asdict(config), "git_revision": git_revision(), "device": str(device)},
        indent=1))
    data = build(config.data_config(), data_root, workers=workers, progress=progress)
    torch.manual_seed(config.seed)
    learner = learner_class(config.model_args, config.data_config())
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
        return {"format": CHECKPOINT_FORMAT, "model": config.model, "module": learner_class.__module__,
                "config": asdict(config),
                "git_revision": git_revision(), "step": step, "metrics": metrics,
                "state_dict": module.state_dict()}

    def checkpoint(step: int) -> None:
        save_atomic(out / "checkpoint.pt", payload(step))
        save_atomic(out / "resume.pt", {"state_dict": module.state_dict(), "step": step,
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
        batch = to_device(learner.train_batch(data, rng, config.batch, train_items), device)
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
                save_atomic(out / "best.pt", payload(done))
        if done % config.checkpoint_every == 0 or done in (config.steps, stop_at):
            checkpoint(done)
        if done == stop_at:
            break
    log.close()
    if start >= config.steps and not (out / "checkpoint.pt").exists():
        checkpoint(start)
    return out / "checkpoint.pt"
