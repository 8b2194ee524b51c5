"""Shipped checkpoints: ``checkpoints/NAME.pt`` plus ``checkpoints/manifest.json``, which records for
each its model, setup, fold, resolution, training steps, git revision and validation metrics.

``phyre-ros checkpoints ship RUN_DIR --name NAME`` copies a finished run's checkpoint (weights, config
and metrics, no optimiser state) into the repository and updates the manifest.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

CHECKPOINT_DIR = Path(__file__).resolve().parent.parent / "checkpoints"
MAX_SHIPPED_BYTES = 8_000_000  # "a few MB each"


def ship(run_dir: Path, name: str, directory: Path = CHECKPOINT_DIR) -> dict:
    from fwd_model_node.training import load_checkpoint
    source = Path(run_dir) / "checkpoint.pt" if Path(run_dir).is_dir() else Path(run_dir)
    payload = load_checkpoint(source)
    config = payload["config"]
    if payload["step"] < config["steps"]:
        raise ValueError(f"{source} stopped at step {payload['step']} of {config['steps']}: "
                         f"finish training first")
    size = source.stat().st_size
    if size > MAX_SHIPPED_BYTES:
        raise ValueError(f"{source} is {size / 1e6:.1f} MB; shipped checkpoints stay under "
                         f"{MAX_SHIPPED_BYTES / 1e6:.0f} MB")
    directory.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, directory / f"{name}.pt")
    entry = {"file": f"{name}.pt", "model": config["model"], "setup": config["setup"],
             "fold": config["fold"], "preset": config["preset"],
             "resolution": config["data"].get("resolution", 64), "steps": payload["step"],
             "model_args": config["model_args"], "git_revision": payload["git_revision"],
             "metrics": payload["metrics"], "bytes": size}
    manifest_path = directory / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    manifest[name] = entry
    manifest_path.write_text(json.dumps(dict(sorted(manifest.items())), indent=1) + "\n")
    return entry
