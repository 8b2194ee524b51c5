"""Shipped checkpoints: ``checkpoints/NAME.pt`` plus ``checkpoints/manifest.json``, which records for
each its model, setup, fold, resolution, training steps, git revision and validation metrics.

``phyre-ros checkpoints ship RUN_DIR --name NAME`` copies a finished run's best-on-validation
checkpoint (weights, config and metrics, no optimiser state) into the repository and updates the
manifest.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

CHECKPOINT_DIR = Path(__file__).resolve().parent.parent / "checkpoints"
MAX_SHIPPED_BYTES = 8_000_000  # "a few MB each"


def ship(run_dir: Path, name: str, directory: Path = CHECKPOINT_DIR) -> dict:
    from fwd_model_node.training import load_checkpoint
    run_dir = Path(run_dir)
    last = load_checkpoint(run_dir / "checkpoint.pt")
    if last["step"] < last["config"]["steps"]:
        raise ValueError(f"{run_dir} stopped at step {last['step']} of {last['config']['steps']}: "
                         f"finish training first")
    # The step chosen on validation (dev tasks) when there is one, else the last.
    source = run_dir / "best.pt" if (run_dir / "best.pt").exists() else run_dir / "checkpoint.pt"
    payload = load_checkpoint(source)
    config = payload["config"]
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
