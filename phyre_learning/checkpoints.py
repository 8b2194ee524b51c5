"""Checkpoints: writing and reading them, which one of a run to use, and shipping one.

A checkpoint is a dict saved with ``torch.save`` and always read with ``weights_only=True``: the
weights, the full training config, the module that defines its model, the git revision, the step and
the metrics of that step. Shipped checkpoints are ``checkpoints/NAME.pt`` plus
``checkpoints/manifest.json``, which records for each its model, setup, fold, task set, resolution,
training steps, git revision and validation metrics; ``phyre-ros checkpoints ship RUN_DIR --name NAME``
copies a finished run's best-on-validation checkpoint (no optimiser state) there and updates the
manifest. A checkpoint trained on another task set than a run's is *stale* for that run: its train
and test tasks are not the run's (``stale_for``).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch

CHECKPOINT_FORMAT = 1
CHECKPOINT_DIR = Path(__file__).resolve().parent.parent / "checkpoints"
MAX_SHIPPED_BYTES = 8_000_000  # "a few MB each"
MANIFEST = CHECKPOINT_DIR / "manifest.json"
# Training configs from before task sets had names hold none: every one of them was trained on this.
FIRST_TASK_SET = "spec"


def trained_task_set(config: dict) -> str:
    """The task set a training config (a checkpoint's ``config``) took its tasks from."""
    return config.get("task_set", FIRST_TASK_SET)


def read_manifest(path: Path = MANIFEST) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def stale_for(checkpoint: Path | str, task_set: str, manifest_path: Path = MANIFEST) -> str | None:
    """Why a shipped checkpoint does not belong to a run on ``task_set`` (None when it does, or
    when it is not a shipped one: a run directory's own config is checked as it loads)."""
    path = Path(checkpoint).resolve()
    for name, entry in read_manifest(manifest_path).items():
        if manifest_path.parent.resolve() / entry["file"] == path:
            trained = entry.get("task_set", FIRST_TASK_SET)
            if trained != task_set:
                return (f"{name} was trained on the {trained} task set, this run uses {task_set}: "
                        f"its test tasks may be ones it trained on, and its numbers are not the "
                        f"task set's")
    return None


def shipped_for(name: str, task_set: str, directory: Path = CHECKPOINT_DIR) -> Path:
    """The shipped checkpoint ``name`` as trained on ``task_set``: ``name`` itself when it was,
    else ``name_TASKSET`` where one is shipped (the demo's Dec[Joint] on the set it replaced), else
    ``name`` (a launch with it says it is stale)."""
    manifest = read_manifest(directory / "manifest.json")
    for candidate in (name, f"{name}_{task_set}"):
        entry = manifest.get(candidate)
        if entry and entry.get("task_set", FIRST_TASK_SET) == task_set:
            return directory / entry["file"]
    return directory / f"{name}.pt"


def save_atomic(path: Path, payload: dict) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)  # atomic: a crash never leaves a broken checkpoint


def load_checkpoint(path: Path | str) -> dict:
    """A checkpoint file, or a run directory's ``checkpoint.pt``."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch's unpickler raises whatever it trips on in a foreign file
        raise ValueError(f"{path} is not a phyre-ros checkpoint (torch cannot read it: "
                         f"{type(err).__name__})") from err
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise ValueError(f"{path} is not a phyre-ros checkpoint (format {found})")
    return payload


def chosen_checkpoint(run_dir: Path) -> Path:
    """The checkpoint of a run to use: the step chosen on validation (dev tasks, ``best.pt``) when
    there is one, else the last."""
    best = Path(run_dir) / "best.pt"
    return best if best.exists() else Path(run_dir) / "checkpoint.pt"


def ship(run_dir: Path, name: str, directory: Path = CHECKPOINT_DIR) -> dict:
    run_dir = Path(run_dir)
    last = load_checkpoint(run_dir / "checkpoint.pt")
    if last["step"] < last["config"]["steps"]:
        raise ValueError(f"{run_dir} stopped at step {last['step']} of {last['config']['steps']}: "
                         f"finish training first")
    source = chosen_checkpoint(run_dir)
    payload = load_checkpoint(source)
    config = payload["config"]
    size = source.stat().st_size
    if size > MAX_SHIPPED_BYTES:
        raise ValueError(f"{source} is {size / 1e6:.1f} MB; shipped checkpoints stay under "
                         f"{MAX_SHIPPED_BYTES / 1e6:.0f} MB")
    directory.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, directory / f"{name}.pt")
    entry = {"file": f"{name}.pt", "model": config["model"], "setup": config["setup"],
             "fold": config["fold"], "task_set": trained_task_set(config), "preset": config["preset"],
             "resolution": config["data"].get("resolution", 64), "steps": payload["step"],
             "model_args": config["model_args"], "git_revision": payload["git_revision"],
             "metrics": payload["metrics"], "bytes": size}
    manifest_path = directory / "manifest.json"
    manifest = read_manifest(manifest_path)
    manifest[name] = entry
    manifest_path.write_text(json.dumps(dict(sorted(manifest.items())), indent=1) + "\n")
    return entry
