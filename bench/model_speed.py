"""Speed of every learned model: training samples/s and actions ranked/s.

  python bench/model_speed.py --study runs/study_within_f0 [--steps 20] [--tasks 4] [--k 100]
  python bench/model_speed.py --paper --device cuda [--steps 20] [--k 100]

With ``--study`` (the CPU numbers of the README): the study's trained checkpoints (agents whose
models are not trained yet are left out) and its training data (cpu presets); actions ranked/s is
the whole agent, in-process: simulate the context, roll out, score. Writes
bench/results/model_speed.json.

With ``--paper``: every model at its paper preset (256×256 frames, the paper's widths), untrained,
on ``--device``, with a small 256×256 training set built for the purpose (speed does not depend on
the weights or on how many tasks the set holds). Actions ranked/s is then the model alone: K
actions' validation items through the model's own rollout and / or scoring, simulation excluded.
Writes bench/results/model_speed_paper_DEVICE.json, naming the card.

Run it on an otherwise idle machine: it measures wall time.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_learning.checkpoints import load_checkpoint
from phyre_learning.dataset import TRAIN, build
from phyre_learning.devices import resolve_device, to_device
from phyre_learning.training import TrainConfig, batch_tensors, make_config
from phyre_models import registry
from phyre_models.registry import learner_class
from phyre_ros.study import AGENTS, _spec, needed_models, trained_runs
from search_node.pipeline import InProcessPipeline
from search_node.search import SearchConfig, run_search, select_tasks


def fresh_learner(config: TrainConfig, device: torch.device):
    """(a seeded, untrained learner of ``config`` on ``device``, its training data)."""
    data = build(config.data_config(), progress=False)
    torch.manual_seed(0)
    learner = learner_class(config.model)(config.model_args, config.data_config())
    learner.modules().to(device)
    return learner, data


def training_speed(config: TrainConfig, steps: int, device: torch.device) -> float:
    learner, data = fresh_learner(config, device)
    optimizer = torch.optim.Adam(learner.modules().parameters(), lr=config.lr)
    items = data.items(TRAIN)
    rng = np.random.default_rng(0)
    for i in range(steps + 2):  # drawing the batch counts, as in training
        if i == 2:  # the first steps warm up allocators and caches
            start = _now(device)
        batch = to_device(learner.train_batch(data, rng, config.batch, items), device)
        batch["progress"] = 0.5  # halfway through any noise schedule
        loss, _ = learner.loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return steps * config.batch / (_now(device) - start)


def _now(device: torch.device) -> float:
    if device.type == "cuda":
        torch.cuda.synchronize(device)  # GPU work is asynchronous: wait for it before timing
    return time.perf_counter()


@torch.no_grad()
def model_ranking_speed(config: TrainConfig, k: int, device: torch.device) -> float:
    """Actions per second through the model alone: K training items' context through the rollout
    (forward models) and / or the score (classifiers), as ``validate`` runs them."""
    learner, data = fresh_learner(config, device)
    learner.modules().eval()
    batch = batch_tensors(data, data.items(TRAIN)[:k], device)
    run = learner.val_scores if learner.kind in ("classifier", "joint") else learner.val_rollout
    run(batch)  # warm-up
    start = _now(device)
    run(batch)
    return len(batch["labels"]) / (_now(device) - start)


def ranking_speed(agent, models: Path, setup: str, fold: int, tasks: int, k: int) -> float:
    cache = ActionCache.load(SHIPPED_CACHE)
    config = SearchConfig(setup=setup, fold=fold, tasks_per_template=1, k=k, tau=agent.tau,
                          tau_prime=max(agent.tau_primes))
    task_ids = select_tasks(config, list(load_tasks()))[:tasks]
    pipeline = InProcessPipeline(_spec(agent.fwd, models), _spec(agent.classifier, models))
    report = run_search(config, cache, pipeline, task_ids=task_ids)
    return report["actions_scored_per_s"]


# The paper-scale speed set: the paper presets' 256×256 frames, few tasks (speed only).
PAPER_BENCH_DATA = {"positives": 8, "negatives": 8, "train_tasks": 32, "val_tasks": 2, "val_k": 10}


def cpu_study(args, results: dict) -> None:
    study = Path(args.study)
    config = json.loads((study / "study.json").read_text())["config"]
    device = torch.device("cpu")
    for model in trained_runs():
        if (study / "models" / model / "checkpoint.pt").exists():
            run_config = TrainConfig(**load_checkpoint(study / "models" / model)["config"])
            results["train_samples_per_s"][model] = training_speed(run_config, args.steps, device)
            print(f"train {model}: {results['train_samples_per_s'][model]:.0f} samples/s")
    for agent in AGENTS:
        if not all((study / "models" / m / "checkpoint.pt").exists() for m in needed_models([agent])):
            continue  # not trained in this study (yet)
        results["ranked_actions_per_s"][agent.name] = ranking_speed(
            agent, study / "models", config["setup"], config["fold"], args.tasks, args.k)
        print(f"rank {agent.name} (tau'={max(agent.tau_primes)}): "
              f"{results['ranked_actions_per_s'][agent.name]:.0f} actions/s")


def paper_scale(args, results: dict) -> torch.device:
    device = resolve_device(args.device)
    results["device"] = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    results["data"] = PAPER_BENCH_DATA
    for model in registry.names("train"):
        config = make_config(learner_class(model), "ball_within_template", 0, "paper",
                             data=PAPER_BENCH_DATA,
                             **({"batch": args.batch} if args.batch else {}))
        results["train_samples_per_s"][model] = training_speed(config, args.steps, device)
        results["ranked_actions_per_s"][model] = model_ranking_speed(config, args.k, device)
        print(f"{model} (paper preset, {results['device']}): train "
              f"{results['train_samples_per_s'][model]:.1f} samples/s, model alone "
              f"{results['ranked_actions_per_s'][model]:.1f} actions/s")
    return device


def main():
    ap = argparse.ArgumentParser()
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--study", help="a CPU study directory: its trained models")
    mode.add_argument("--paper", action="store_true", help="the paper presets, untrained")
    ap.add_argument("--device", default="auto", help="--paper only: auto, cpu, cuda, cuda:N")
    ap.add_argument("--batch", type=int, help="--paper only: override the presets' batch size")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--tasks", type=int, default=4)
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--out", help="default: bench/results/model_speed[_paper_DEVICE].json")
    args = ap.parse_args()
    results = {"command": "python " + " ".join(sys.argv), "git_revision": git_revision(),
               "torch_threads": torch.get_num_threads(),
               "train_samples_per_s": {}, "ranked_actions_per_s": {}}
    if args.paper:
        default = f"bench/results/model_speed_paper_{paper_scale(args, results).type}.json"
    else:
        cpu_study(args, results)
        default = "bench/results/model_speed.json"
    out = Path(args.out or default)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"→ {out}")


if __name__ == "__main__":
    main()
