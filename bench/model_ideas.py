"""Ideas for ranking faster, each measured against the same-run baseline before it is kept.

  python bench/model_ideas.py [--repeats 5]

For the shipped Dec[Joint] 1f (rollout of τ′ = 10 + its Conv3D-Latent score, the decoder idle) and
the DQN (its score of the first frame and the action), on one batch of real context frames, one
process, interleaved so that a busy machine slows every variant alike:

* baseline: what the nodes run (inference mode, torch threads 1, batch 50, NCHW);
* two torch threads; channels-last memory format; ``torch.compile`` of the convolution stacks;
  batches of 100 and 200; for Dec[Joint], decoding every frame (what the search did before
  frames nobody reads were skipped); for the DQN, every whole frame through its stem and first
  stage (what it did before it computed them on the scene and a patch around each ball).

Prints actions/s of each and its ratio to the baseline; writes bench/results/model_ideas.json.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from phyre_bench.batch import simulate_many
from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.constants import INVALID, TASK_SET
from phyre_bench.render import downsample
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_learning.checkpoints import shipped_for
from phyre_models import RolloutBatch, make_classifier, make_forward_model

JOINT = f"checkpoints/{shipped_for('dec_joint_within_f0', TASK_SET).name}"
DQN = f"checkpoints/{shipped_for('dqn_within_f0', TASK_SET).name}"
# A task of template 00012 (00012:032 in the spec set, where these ideas were first measured).
TASK = "00012:032" if TASK_SET == "spec" else min(t for t in load_tasks() if t.startswith("00012:"))


def context_frames(count: int) -> tuple[np.ndarray, np.ndarray]:
    cache = ActionCache.load(SHIPPED_CACHE)
    statuses = cache.statuses_for(TASK)
    actions = cache.actions[statuses != INVALID][:count]
    _, frames, _ = simulate_many(TASK, actions, 1, frames_only=True)
    return actions, frames


def joint_runner(batch: int, decode_all: bool = False, compiled: bool = False):
    fwd, cls = make_forward_model(f"dec_joint:{JOINT}"), make_classifier(f"conv3d_latent:{JOINT}")
    actions, frames = context_frames(batch)
    task = load_tasks()[TASK]
    if compiled:  # the convolution stacks, which hold all the FLOPs
        fwd.learner.net.encoder.net = torch.compile(fwd.learner.net.encoder.net)
        fwd.learner.net.dynamics.net = torch.compile(fwd.learner.net.dynamics.net)
        cls.learner.head.net = torch.compile(cls.learner.head.net)

    def run():
        result = fwd.rollout(RolloutBatch(task, actions, frames, 10,
                                          None if decode_all else np.arange(0)))
        cls.score_prefixes(frames, result.latents, actions, [11])
    return run, batch, [fwd.learner.net, cls.learner.head]


def dqn_runner(batch: int, compiled: bool = False, whole_frames: bool = False):
    dqn = make_classifier(f"dqn:{DQN}")
    actions, frames = context_frames(batch)
    if compiled:
        dqn.learner.net = torch.compile(dqn.learner.net)
    if whole_frames:  # every frame through the stem and first stage, as before scene_features
        net = dqn.learner.net
        first = torch.from_numpy(downsample(np.ascontiguousarray(frames[:, 0]),
                                            dqn.learner.data.resolution))
        held = torch.from_numpy(actions.astype(np.float32))

        @torch.no_grad()
        def run():
            return torch.sigmoid(net(first, held)).numpy()
        return run, batch, [net]
    return (lambda: dqn.score_prefixes(frames, None, actions, [1])), batch, [dqn.learner.net]


def rate(run, count: int, repeats: int) -> float:
    run()  # warm-up (and compilation)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return count / best


@contextlib.contextmanager
def variant(name: str, modules):
    threads = torch.get_num_threads()
    if name == "two threads":
        torch.set_num_threads(2)
    # The 2-D layers' weights; a convolution runs channels-last when its weight is.
    planar = [m for module in modules for m in module.modules() if isinstance(m, torch.nn.Conv2d)]
    if name == "channels-last":
        for m in planar:
            m.to(memory_format=torch.channels_last)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        if name == "channels-last":
            for m in planar:
                m.to(memory_format=torch.contiguous_format)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="bench/results/model_ideas.json")
    args = ap.parse_args()
    torch.set_num_threads(1)  # as every node of the graph runs
    results = {"command": "python " + " ".join(sys.argv), "git_revision": git_revision(), "models": {}}
    for model, make in (("dec_joint", joint_runner), ("dqn", dqn_runner)):
        base_run, base_count, modules = make(50)
        ideas = {"two threads": (base_run, base_count), "channels-last": (base_run, base_count),
                 "batch 100": make(100)[:2], "batch 200": make(200)[:2]}
        if model == "dec_joint":
            ideas["decode every frame"] = joint_runner(50, decode_all=True)[:2]
        else:
            ideas["whole frames"] = dqn_runner(50, whole_frames=True)[:2]
        ideas["torch.compile"] = make(50, compiled=True)[:2]
        baseline = []
        row = {}
        for name, (run, count) in ideas.items():
            baseline.append(rate(base_run, base_count, args.repeats))
            with variant(name, modules):
                row[name] = rate(run, count, args.repeats)
        baseline.append(rate(base_run, base_count, args.repeats))
        base = float(np.median(baseline))
        results["models"][model] = {"baseline_actions_per_s": base, "ideas_actions_per_s": row,
                                    "ratio_to_baseline": {k: v / base for k, v in row.items()}}
        print(f"{model}: baseline {base:.0f} actions/s")
        for name, value in row.items():
            print(f"  {name}: {value:.0f} actions/s ({value / base:.2f}x)")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))
    print(f"→ {args.out}")


if __name__ == "__main__":
    main()
