"""CPU speed of every learned model: training samples/s (cpu preset, real training data) and actions
ranked/s (simulate context → rollout → score, in-process, K actions of one task at a time).

  python bench/model_speed.py --study runs/study_within_f0 [--steps 20] [--tasks 4] [--k 100]

Uses the study's trained checkpoints (agents whose models are not trained yet are left out) and its
training data; writes bench/results/model_speed.json.
Run it on an otherwise idle machine: it measures wall time.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from fwd_model_node.dataset import TRAIN, build
from fwd_model_node.training import TrainConfig, learner_class, load_checkpoint, training_batch
from phyre_ros.study import AGENTS, MODELS, _spec, needed_models
from phyre_sim_node.cache import SHIPPED_CACHE, ActionCache
from search_node.evaluate import git_revision
from search_node.pipeline import InProcessPipeline
from search_node.search import SearchConfig, run_search, select_tasks
from phyre_sim_node.taskset import load_tasks


def training_speed(run: Path, steps: int) -> float:
    config = TrainConfig(**load_checkpoint(run)["config"])
    data = build(config.data_config(), progress=False)
    torch.manual_seed(0)
    learner = learner_class(config.model)(config.model_args, config.data_config())
    optimizer = torch.optim.Adam(learner.modules().parameters(), lr=config.lr)
    items = data.items(TRAIN)
    rng = np.random.default_rng(0)
    for i in range(steps + 2):  # drawing the batch counts, as in training
        if i == 2:  # the first steps warm up allocators and caches
            start = time.perf_counter()
        batch = training_batch(learner, data, rng, config.batch, items)
        batch["progress"] = 0.5  # halfway through any noise schedule
        loss, _ = learner.loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return steps * config.batch / (time.perf_counter() - start)


def ranking_speed(agent, models: Path, setup: str, fold: int, tasks: int, k: int) -> float:
    cache = ActionCache.load(SHIPPED_CACHE)
    config = SearchConfig(setup=setup, fold=fold, tasks_per_template=1, k=k, tau=agent.tau,
                          tau_prime=max(agent.tau_primes))
    task_ids = select_tasks(config, list(load_tasks()))[:tasks]
    pipeline = InProcessPipeline(_spec(agent.fwd, models), _spec(agent.classifier, models))
    report = run_search(config, cache, pipeline, task_ids=task_ids)
    return report["actions_scored_per_s"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--study", required=True)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--tasks", type=int, default=4)
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--out", default="bench/results/model_speed.json")
    args = ap.parse_args()
    study = Path(args.study)
    config = json.loads((study / "study.json").read_text())["config"]
    results = {"command": f"python bench/model_speed.py --study {args.study} --steps {args.steps} "
                          f"--tasks {args.tasks} --k {args.k}",
               "git_revision": git_revision(), "torch_threads": torch.get_num_threads(),
               "train_samples_per_s": {}, "ranked_actions_per_s": {}}
    for model in MODELS:
        if (study / "models" / model / "checkpoint.pt").exists():
            results["train_samples_per_s"][model] = training_speed(study / "models" / model,
                                                                   args.steps)
            print(f"train {model}: {results['train_samples_per_s'][model]:.0f} samples/s")
    for agent in AGENTS:
        if not all((study / "models" / m / "checkpoint.pt").exists() for m in needed_models([agent])):
            continue  # not trained in this study (yet)
        results["ranked_actions_per_s"][agent.name] = ranking_speed(
            agent, study / "models", config["setup"], config["fold"], args.tasks, args.k)
        print(f"rank {agent.name} (tau'={max(agent.tau_primes)}): "
              f"{results['ranked_actions_per_s'][agent.name]:.0f} actions/s")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
