"""Offline tools on a run's rollouts.mcap: FPA per rollout second and per template, and replay of the
recorded rollouts through a classifier node (no forward model runs)."""
from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message

from phyre_bench import agents
from phyre_bench.fpa import fpa
from phyre_bench.render import upsample
from phyre_models import ModelSpec
from phyre_models.registry import classifier_reads, gives_latents
from phyre_msgs.msg import RolloutRecord
from ros_glue import convert
from search_node.recording import ROLLOUT_TOPIC, read_messages
from search_node.search import ranking_report


def read_records(path: Path | str):
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no MCAP log at {path}")
    for _, _, data, _ in read_messages(path, ROLLOUT_TOPIC, on_cut=_warn):
        yield deserialize_message(data, RolloutRecord)


def _warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def fpa_table(path: Path | str) -> dict:
    """Mean FPA (percent) per rollout second, per template and per model over sampled rollouts."""
    per_second: list[list[float]] = []
    per_template: dict[str, list[float]] = defaultdict(list)
    per_model: dict[str, list[float]] = defaultdict(list)
    no_motion: list[float] = []  # the no-motion reference: the last context frame, repeated
    count = 0
    for rec in read_records(path):
        if rec.gt_frames.count == 0:
            continue
        gt = convert.frames_from_msg(rec.gt_frames)
        # A run whose models work at fewer pixels draws its context and predictions at that size:
        # compare them at the truth's size, repeated as the models repeat their predictions.
        pred = upsample(convert.frames_from_msg(rec.predicted), gt.shape[-1])
        scores = 100 * fpa(pred, gt)
        last = upsample(convert.frames_from_msg(rec.context)[-1:], gt.shape[-1])
        no_motion += (100 * fpa(np.repeat(last, len(gt), axis=0), gt)).tolist()
        for t, value in enumerate(scores):
            while len(per_second) <= t:
                per_second.append([])
            per_second[t].append(float(value))
        per_template[rec.task_id.split(":")[0]].append(float(scores.mean()) if len(scores) else 100.0)
        per_model[rec.model].append(float(scores.mean()) if len(scores) else 100.0)
        count += 1
    if count == 0:
        raise ValueError(f"{path} holds no rollouts with ground-truth frames")
    return {"rollouts": count,
            "per_second": [float(np.mean(v)) for v in per_second],
            "mean": float(np.mean([x for v in per_second for x in v])) if per_second else 100.0,
            "no_motion_mean": float(np.mean(no_motion)) if no_motion else 100.0,
            "per_template": {t: float(np.mean(v)) for t, v in sorted(per_template.items())},
            "per_model": {m: float(np.mean(v)) for m, v in sorted(per_model.items())}}


def plot_fpa(table: dict, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 3.2))
    seconds = np.arange(1, len(table["per_second"]) + 1)
    ax.plot(seconds, table["per_second"], marker="o")
    ax.set_xlabel("rollout second τ′")
    ax.set_ylabel("FPA (%)")
    ax.set_title(f"FPA over {table['rollouts']} rollouts")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def check_replayable(records, classifier: ModelSpec) -> None:
    """Refuse (ValueError, one line) a replay that could not score what the run scored: a latent
    classifier on rollouts whose latents were not recorded, or a frame classifier on rollouts
    whose predicted frames were not made."""
    reads = classifier_reads(classifier)
    if reads == "first_frame":
        return
    with_latents = {}
    missing_latents = missing_frames = 0
    for rec in records:
        if rec.model not in with_latents:
            with_latents[rec.model] = gives_latents(rec.model)
        if not len(rec.latent_shape) and with_latents[rec.model]:
            missing_latents += 1
            if reads == "latents":
                continue  # these rollouts were scored on latents: frames would not stand in
        if rec.tau_prime and rec.predicted.count == 0:
            missing_frames += reads == "frames" or not with_latents[rec.model]
    if reads == "latents" and missing_latents:
        raise ValueError(f"{classifier.name} scores the forward model's latents, and the log holds "
                         f"none for {missing_latents} of {len(records)} rollouts: launch with "
                         f"--record-latents to replay it")
    if missing_frames:
        raise ValueError(f"{classifier.name} scores predicted frames, and the log holds none for "
                         f"{missing_frames} of {len(records)} rollouts (only the FPA samples' "
                         f"were recorded): launch with --all-frames to replay it")


def replay_attempts(records, scores: np.ndarray) -> dict[str, list[int]]:
    """Rank each task's recorded rollouts by the new scores (ties: recorded order) → attempts."""
    by_task: dict[str, list[int]] = defaultdict(list)
    for i, rec in enumerate(records):
        by_task[rec.task_id].append(i)
    out = {}
    for task_id, idx in by_task.items():
        statuses = np.array([records[i].gt_status for i in idx])
        order = agents.ranked(scores[idx])
        out[task_id] = agents.attempts_in_order(statuses, order)
    return out


def replay_report(records, scores, cache, search_config: dict, source: Path | str,
                  classifier: str) -> dict:
    """The run's report again, from recorded rollouts and new scores; OPTIMAL/RAND as the run
    had them: from the cache, or, for sampled actions, from the recorded statuses in order."""
    config = dict(search_config, classifier=classifier, replayed_from=str(source))
    if search_config.get("actions", "cache") == "cache":
        statuses = {task_id: cache.statuses_for(task_id) for task_id in {r.task_id for r in records}}
    else:  # every valid sampled action is recorded, in the order it was sampled
        statuses = defaultdict(list)
        for rec in records:
            statuses[rec.task_id].append(rec.gt_status)
        statuses = {task_id: np.array(s, np.int8) for task_id, s in statuses.items()}
    return ranking_report(config, replay_attempts(records, scores), statuses, search_config["k"])


def write_json(obj: dict, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1))
    return path
