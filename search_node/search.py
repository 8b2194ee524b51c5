"""Rank-by-forward-prediction evaluation (the seed paper's agent, §3): for every test task, take K
actions (the cache's first K, or K sampled like PHYRE's action generator with another seed),
simulate the τ context frames, roll the forward model out for τ′ seconds, score each rollout with
the classifier, and attempt the actions in score order.

The loop is written against a ``Pipeline`` (simulate → rollout → score, each on a batch), so the same
code runs in-process and through the ROS graph; only the pipeline differs. The three stages work at
the same time on consecutive batches (``overlap.py``). Statuses of the attempts come
from the action cache, or, for sampled actions, from the simulator, which then runs each context
simulation on to its end. The report extends ``phyre-ros eval``'s with OPTIMAL(K) and RAND on the
same tasks and actions.
"""
from __future__ import annotations

import os
import time
import zlib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from phyre_bench import agents
from phyre_bench.actions import action_space
from phyre_bench.baselines import per_template
from phyre_bench.constants import INVALID, MAX_FRAMES, SCENE_SIZE
from phyre_bench.folds import get_fold
from phyre_bench.metrics import auccess, success_at
from phyre_bench.render import check_resolution
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_bench.world import valid_mask
from phyre_models.interfaces import trim_latents

from .overlap import overlapped

# The code this process runs, read as it starts: a report names it even if commits land while a
# long evaluation runs (HEAD read at the end would name code the run never ran).
REVISION = git_revision()


@dataclass
class SearchConfig:
    setup: str = "ball_within_template"
    fold: int = 0
    tasks_per_template: int = 2  # 0: every test task
    tasks: tuple = ()  # an explicit subset of task ids instead of the fold's test tasks
    k: int = 100  # actions ranked per task (the cache's first K)
    tau: int = 3  # context frames (seconds)
    tau_prime: int = 10  # predicted seconds
    # Actions per service call. 100 ranked the DQN 1.15 × and oracle + touch 1.13 × as fast
    # through the graph as 50 did (each call's fixed cost in every node is shared by twice as many
    # actions); bench/results/batch_size.json.
    batch: int = 100
    fwd: str = "oracle"
    classifier: str = "touch"
    gt_samples: int = 4  # rollouts per task whose ground-truth frames are recorded (for FPA)
    record_latents: bool = False  # also record the forward model's latents (large for pixel models)
    # Which rollouts' predicted frames are made: "all", or "sampled", the gt_samples rollouts per
    # task that FPA compares with the truth. "sampled" is for classifiers that score latents or
    # the first frame only; a forward model's decoder is then idle.
    predicted_frames: str = "all"
    # Which rollouts' predicted frames the log holds: "sampled" (those FPA reads) or "all" (every
    # one made, which a replay through a frame classifier needs). Compressing every rollout's
    # frames took most of the search node's time for the oracle.
    record_frames: str = "sampled"
    # Side in px of the context frames the simulator draws (a divisor of 256). The forward model
    # predicts at it and the classifier reads it: the launcher picks the size both models read
    # (``registry.context_resolution``), so a 64-px model gets no 256-px frames to shrink. The
    # ground truth for FPA stays at 256 px.
    context_resolution: int = SCENE_SIZE
    # "cache": the cache's first K; "uniform:SEED": K from PHYRE's action generator with SEED;
    # "refine:SEED": the first half of those, then as many again drawn around the best-scored.
    actions: str = "cache"


PREDICTED_FRAMES = ("all", "sampled")  # the values of predicted_frames and record_frames
MAX_SWEEP = 32  # τ′ values one goal may ask for: each gets a directory and a log of its own
UNKNOWN = 2  # a sampled action's status before the simulator gives it (never a real status)
REFINE_TOP = 10  # refine: the first round's best-scored actions the second round is drawn around
REFINE_STEP = 0.05  # refine: the Gaussian step per action coordinate (5 % of the range)
REFINE_TRIES = 100  # refine: rounds of draws before giving up on finding enough valid ones


@dataclass
class Rollout:
    """One scored rollout, as the recorder stores it."""

    task_id: str
    action: np.ndarray  # 3
    model: str
    model_version: str
    context: np.ndarray  # τ×H×W
    predicted: np.ndarray | None  # τ′×H×W, None when not made (predicted_frames = "sampled")
    score: float
    gt_status: int  # from the cache
    gt_frames: np.ndarray | None  # τ′×H×W when sampled
    timings_ms: dict
    latents: np.ndarray | None = None  # the forward model's, when config.record_latents
    served_by: dict = field(default_factory=dict)  # role → the node that served its batch
    # The context as the simulator sent it, for a recorder that stores it as it came (a pipeline
    # that passes_messages puts the batch's rows under wire["context_rows"])
    context_wire: object = None


class Pipeline(Protocol):
    """A pipeline whose forward model rolls out from object states (IN, Tx) says so with a true
    ``reads_states`` attribute; the search then asks ``simulate`` for the context's states and
    hands them to ``rollout``. It reads the attribute for every batch, as it sends the batch to
    ``simulate``: in the graph, the model that serves may change. A pipeline without the
    attribute is never asked for states.

    A pipeline whose calls may be served by one of several nodes says so with a true
    ``names_servers``: each call then gets a ``served`` dict, where it puts the node that served
    it under its role ("simulator", "forward_model", "classifier"), and the log records it. Its
    ``in_flight``, if it has one, is how many batches each stage keeps under way (default 2).

    A pipeline that carries a batch in messages may pass them on unchanged: with a true
    ``passes_messages`` each call of the batch gets the same ``wire`` dict to keep them in, and
    ``rollout`` gets ``decode``, false where the search reads none of the predicted frames (it
    then returns None for them, and ``score`` finds them in ``wire``); its ``simulate`` may
    likewise return None for the states it keeps there for ``rollout``. Its ``release(wire)``, if
    it has one, is called once a batch is scored and recorded, before the batch's arrays go."""

    def simulate(self, task_id: str, actions: np.ndarray, frames: int,
                 resolution: int = SCENE_SIZE, to_end: bool = False, states: bool = False
                 ) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, np.ndarray]:
        """→ (statuses K, K×frames×R×R colour-code frames at 1 fps, padded with the last frame;
        R = ``resolution``), and with ``states`` a third item: the K×frames×N×14 float32 object
        states of the same seconds (``World.features``), padded alike. The statuses are final
        only ``to_end`` (each run goes on past its frames); otherwise they only tell INVALID
        apart."""

    def rollout(self, task_id: str, actions: np.ndarray, context: np.ndarray, tau_prime: int,
                frames_for: np.ndarray | None = None, states: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray | None, str, str]:
        """→ (K×τ′×H×W predicted frames, or those of the rollouts ``frames_for`` lists, latents or
        None, model name, model version). ``states``: the context's object states, as
        ``simulate`` gave them (passed only to a pipeline that ``reads_states``)."""

    def score(self, context: np.ndarray, predicted: np.ndarray | None,
              latents: np.ndarray | None, actions: np.ndarray, lengths: list[int]) -> np.ndarray:
        """K×τ×H×W context frames and K×τ′×H×W predicted ones (None when the latents are all the
        classifier reads), the forward model's latents, K×3 actions → P×K scores: each rollout,
        its context then its prediction, scored on its first n frames for every n of the P
        ``lengths``."""


def action_mode(actions: str) -> tuple[str, int | None]:
    """``SearchConfig.actions`` → ("cache", None), ("uniform", SEED) or ("refine", SEED); else
    ValueError."""
    if actions == "cache":
        return "cache", None
    kind, _, seed = actions.partition(":")
    if kind not in ("uniform", "refine") or not seed.isdigit() or int(seed) >= 2 ** 32:
        raise ValueError(f"actions must be 'cache', 'uniform:SEED' or 'refine:SEED' (SEED in "
                         f"0..2^32-1), not {actions!r}")
    return kind, int(seed)


def run_dir(out, tau_prime: int, sweep: bool):
    """Where one τ′'s report.json and rollouts.mcap go: OUT, or OUT/tau_prime_N/ in a sweep."""
    return out / f"tau_prime_{tau_prime}" if sweep else out


def select_tasks(config: SearchConfig, task_ids) -> list[str]:
    if config.tasks:
        unknown = sorted(set(config.tasks) - set(task_ids))
        if unknown:
            raise ValueError(f"unknown tasks {unknown[:5]}")
        return list(config.tasks)
    test = get_fold(config.setup, config.fold, task_ids).test
    if config.tasks_per_template <= 0:
        return list(test)
    chosen, count = [], {}
    for task_id in test:
        template = task_id.split(":")[0]
        if count.get(template, 0) < config.tasks_per_template:
            chosen.append(task_id)
            count[template] = count.get(template, 0) + 1
    return chosen


@dataclass
class _Batch:
    """Up to ``config.batch`` actions of one task on their way through the stages."""

    task_id: str
    index: np.ndarray  # indices of the actions among the task's K
    sampled: np.ndarray  # positions in the batch whose ground truth is recorded (for FPA)
    statuses: np.ndarray | None = None  # B, from the simulator (sampled actions only)
    context: np.ndarray | None = None  # B×τ×H×W
    states: np.ndarray | None = None  # B×τ×N×14, the context's object states (for reads_states)
    truth: np.ndarray | None = None  # len(sampled)×τ′×256×256
    predicted: np.ndarray | None = None  # B×τ′×H×W, or len(sampled)×… (frames_for = sampled)
    frames_for: np.ndarray | None = None
    latents: np.ndarray | None = None
    model: str = ""
    version: str = ""
    scores: np.ndarray | None = None  # P×B, one row per τ′
    timings_ms: dict = field(default_factory=dict)  # per action, per stage
    served: dict = field(default_factory=dict)  # role → node, from a pipeline that names_servers
    wire: dict = field(default_factory=dict)  # its messages, for a pipeline that passes_messages

    def release(self) -> None:
        """Drop the arrays once the batch is recorded: a fold's batches would not fit in memory
        (Dec[Joint]'s latents alone are ~10 MB a batch, ~7 GB a fold)."""
        self.context = self.states = self.truth = self.predicted = self.latents = None
        self.scores, self.wire = None, {}


class _Ranking:
    """The stages of one evaluation (``overlapped`` runs them at the same time on consecutive
    batches) and what they need: the config, the pipeline, the K actions and the τ′ values."""

    def __init__(self, config: SearchConfig, pipeline: Pipeline, actions: dict[str, np.ndarray],
                 tau_primes: list[int], recording: bool):
        self.config, self.pipeline, self.actions = config, pipeline, actions  # task id → K×3
        self.tau_primes, self.horizon = tau_primes, tau_primes[-1]
        self.recording = recording
        self.to_end = config.actions != "cache"  # no cached statuses
        self.names_servers = bool(getattr(pipeline, "names_servers", False))
        self.passes_messages = bool(getattr(pipeline, "passes_messages", False))

    def _served(self, b: _Batch) -> dict:
        return {"served": b.served} if self.names_servers else {}

    def _wire(self, b: _Batch, **more) -> dict:
        return {"wire": b.wire, **more} if self.passes_messages else {}

    def _reads_predicted(self, b: _Batch) -> bool:
        """Whether the search itself reads the batch's predicted frames: to record them."""
        return self.recording and (self.config.record_frames == "all" or len(b.sampled) > 0)

    def batches(self, task_id: str, statuses: np.ndarray, start: int = 0) -> list[_Batch]:
        """The valid actions from index ``start`` on, in batches; the FPA samples are the task's
        first valid actions."""
        valid = np.flatnonzero(statuses != INVALID)
        sampled = valid[:self.config.gt_samples] if self.recording and start == 0 else valid[:0]
        valid = valid[valid >= start]
        return [_Batch(task_id, idx, np.flatnonzero(np.isin(idx, sampled)))
                for idx in (valid[i:i + self.config.batch]
                            for i in range(0, len(valid), self.config.batch))]

    def simulate(self, b: _Batch) -> _Batch:
        t0 = time.perf_counter()
        # the forward model rolls out from the context's object states: simulate passes them on
        reads_states = bool(getattr(self.pipeline, "reads_states", False))
        out = self.pipeline.simulate(b.task_id, self.actions[b.task_id][b.index], self.config.tau,
                                     self.config.context_resolution, self.to_end,
                                     **({"states": True} if reads_states else {}),
                                     **self._served(b), **self._wire(b))
        statuses, b.context = out[:2]
        if reads_states:
            b.states = out[2]  # None where the pipeline keeps them in the wire
        if self.to_end:
            b.statuses = statuses
        b.timings_ms["simulate"] = 1e3 * (time.perf_counter() - t0) / len(b.index)
        if len(b.sampled):  # ground truth for FPA: one extra small call, outside the timings
            _, gt = self.pipeline.simulate(b.task_id, self.actions[b.task_id][b.index[b.sampled]],
                                           self.config.tau + self.horizon)
            b.truth = gt[:, self.config.tau:]
        return b

    def rollout(self, b: _Batch) -> _Batch:
        """The forward model runs once, for the largest τ′: a model predicts each second from the
        seconds before it only, so the first τ′ seconds of a longer rollout are the τ′ rollout
        (tested for every model), and each shorter τ′ is scored on that prefix."""
        t0 = time.perf_counter()
        actions = self.actions[b.task_id][b.index]
        frames_for = b.sampled if self.config.predicted_frames == "sampled" else None
        states = {"states": b.states} if b.states is not None else {}
        wire = self._wire(b, decode=self._reads_predicted(b))
        b.predicted, b.latents, b.model, b.version = self.pipeline.rollout(
            b.task_id, actions, b.context, self.horizon, frames_for, **states, **self._served(b),
            **wire)
        if b.latents is None and frames_for is not None:
            # A model without latents (e.g. swapped in mid-run): its frames are all a classifier
            # can score, so this batch needs them all.
            frames_for = None
            b.predicted, b.latents, b.model, b.version = self.pipeline.rollout(
                b.task_id, actions, b.context, self.horizon, None, **states, **self._served(b),
                **wire)
        b.frames_for = frames_for
        b.timings_ms["rollout"] = 1e3 * (time.perf_counter() - t0) / len(b.index)
        return b

    def score(self, b: _Batch) -> _Batch:
        """One classifier call scores every τ′. Without every rollout's frames, the classifier
        gets the context frames and the latents, which are all it reads."""
        t0 = time.perf_counter()
        predicted = None if b.frames_for is not None else b.predicted
        b.scores = self.pipeline.score(b.context, predicted, b.latents,
                                       self.actions[b.task_id][b.index],
                                       [self.config.tau + t for t in self.tau_primes],
                                       **self._served(b), **self._wire(b))
        b.timings_ms["score"] = 1e3 * (time.perf_counter() - t0) / len(b.index)
        return b

    def rollouts(self, b: _Batch, statuses: np.ndarray):
        """(τ′, Rollout) for every action of a scored batch, as the recorder stores them."""
        truth = dict(zip(b.sampled.tolist(), b.truth if b.truth is not None else []))
        rows = {j: j for j in range(len(b.index))} if b.frames_for is None else \
            {int(j): n for n, j in enumerate(b.frames_for)}
        if self.config.record_frames == "sampled":
            rows = {j: rows[j] for j in b.sampled.tolist() if j in rows}
        context_rows = b.wire.get("context_rows") or [None] * len(b.index)
        for tau_prime, batch_scores in zip(self.tau_primes, b.scores):
            kept = trim_latents(b.latents, self.horizon - tau_prime)
            for j, i in enumerate(b.index):
                latents = kept[j] if self.config.record_latents and kept is not None else None
                predicted = b.predicted[rows[j], :tau_prime] if j in rows else None
                gt_frames = truth[j][:tau_prime] if j in truth else None
                yield tau_prime, Rollout(b.task_id, self.actions[b.task_id][i], b.model, b.version,
                                         b.context[j], predicted, float(batch_scores[j]),
                                         int(statuses[i]), gt_frames, b.timings_ms, latents,
                                         b.served, context_rows[j])


def run_search(config: SearchConfig, cache, pipeline: Pipeline,
               record: Callable[[Rollout], None] | None = None,
               progress: Callable[[int, int, str], None] | None = None,
               task_ids: list[str] | None = None) -> dict:
    """Evaluate ``config`` on its fold's test tasks; returns the report dictionary."""
    reports = run_sweep(config, cache, pipeline, (config.tau_prime,),
                        record and (lambda _, rollout: record(rollout)), progress, task_ids)
    return reports[config.tau_prime]


def check_config(config: SearchConfig, cache, tau_primes) -> list[str]:
    """The tasks ``config`` evaluates at ``tau_primes``, once every field is checked (else
    ValueError, with the reason): the search node checks a goal with it before it creates any
    file or directory."""
    if not 1 <= config.k <= cache.num_actions:
        raise ValueError(f"k must be in 1..{cache.num_actions} (the cache's actions)")
    if not tau_primes or len(set(tau_primes)) > MAX_SWEEP:
        raise ValueError(f"give 1 to {MAX_SWEEP} tau_prime values (each gets a log of its own)")
    if config.batch < 1:
        raise ValueError(f"batch must be >= 1 (actions per service call), not {config.batch}")
    if config.tau < 1 or min(tau_primes) < 0:
        raise ValueError("tau must be >= 1 and every tau_prime >= 0")
    if config.tau + max(tau_primes) > MAX_FRAMES:
        raise ValueError(f"tau + tau_prime must be at most {MAX_FRAMES}: the frames of a whole "
                         f"run at 1 fps")
    for name in ("predicted_frames", "record_frames"):
        if getattr(config, name) not in PREDICTED_FRAMES:
            raise ValueError(f"{name} must be one of {', '.join(PREDICTED_FRAMES)}")
    check_resolution(config.context_resolution)
    action_mode(config.actions)
    return select_tasks(config, list(load_tasks()))


def checked_out_dir(out_dir: str) -> Path:
    """A goal's ``out_dir``, if it is one the node may write (else ValueError): an absolute path
    (a relative one would land in the node's working directory, not the launcher's) without
    control characters."""
    if not out_dir:
        raise ValueError("out_dir is empty")
    if any(ord(c) < 32 or ord(c) == 127 for c in out_dir):
        raise ValueError(f"out_dir {out_dir!r} holds control characters")
    if not os.path.isabs(out_dir):
        raise ValueError(f"out_dir {out_dir!r} must be absolute (phyre-ros launch resolves it)")
    return Path(out_dir)


class Stopped(Exception):
    """Raised by a ``progress`` callback to end an evaluation after the task it reports (a
    cancelled goal): ``run_sweep`` then reports the tasks finished so far, marked partial."""


def run_sweep(config: SearchConfig, cache, pipeline: Pipeline, tau_primes: tuple,
              record: Callable[[int, Rollout], None] | None = None,
              progress: Callable[[int, int, str], None] | None = None,
              task_ids: list[str] | None = None,
              done: dict[str, dict[int, np.ndarray]] | None = None,
              on_task: Callable[[str, dict[int, np.ndarray]], None] | None = None
              ) -> dict[int, dict]:
    """Evaluate ``config`` at every τ′ of ``tau_primes`` from one rollout per action; returns one
    report per τ′, each as ``run_search`` would write it for that τ′ alone.

    ``done``: the scores (τ′ → K) of tasks finished before (a resumed run): they are not ranked
    again. ``on_task(task_id, scores)`` is called once a task's last rollout is recorded.
    ``progress`` may raise ``Stopped``: the reports then cover the tasks finished up to then, with
    ``"partial": true`` and ``"tasks_planned"`` (none finished: ``Stopped`` goes on up).

    Each task's K actions go through simulate → rollout → score in batches, the three stages
    overlapping (``overlap.overlapped``); invalid actions get -inf and are never rolled out.
    ``record(τ′, rollout)`` sees every rollout, task by task in order (with ``refine``, all
    tasks' first round before the second); timings in the records are per action and shared by
    the τ′s."""
    tasks = check_config(config, cache, tau_primes) if task_ids is None else task_ids
    kind, seed = action_mode(config.actions)
    tau_primes = sorted(set(tau_primes))
    done = done or {}
    actions, statuses = {}, {}
    if kind == "cache":
        for task_id in tasks:
            actions[task_id] = cache.actions[:config.k]
            statuses[task_id] = cache.statuses_for(task_id)[:config.k]
    else:
        uniform = action_space(config.k, seed)
        first = uniform if kind == "uniform" else uniform[:config.k - config.k // 2]
        for task_id in tasks:
            actions[task_id], statuses[task_id] = first, unknown_statuses(task_id, first)
        for task_id in done:  # a resumed task: its actions again, simulated to their statuses
            if kind == "refine":
                actions[task_id] = refined(task_id, first, done[task_id][tau_primes[-1]],
                                           uniform[len(first):], seed)
                statuses[task_id] = unknown_statuses(task_id, actions[task_id])
            valid = np.flatnonzero(statuses[task_id] != INVALID)
            statuses[task_id][valid] = pipeline.simulate(
                task_id, actions[task_id][valid], 0, to_end=True)[0]
    ranking = _Ranking(config, pipeline, actions, tau_primes, record is not None)
    release_wire = getattr(pipeline, "release", None) if ranking.passes_messages else None
    scores = {task_id: done.get(task_id) or {t: np.full(len(actions[task_id]), -np.inf)
                                             for t in tau_primes} for task_id in tasks}
    ranked = {tau_prime: {} for tau_prime in tau_primes}
    finished = 0

    def finish_ready_tasks(left):
        """Report, in task order, every task none of whose batches is left."""
        nonlocal finished
        while finished < len(tasks) and left[tasks[finished]] == 0:
            task_id = tasks[finished]
            if on_task and task_id not in done:
                on_task(task_id, scores[task_id])
            for tau_prime, task_scores in scores[task_id].items():
                ranked[tau_prime][task_id] = agents.attempts_in_order(
                    statuses[task_id], agents.ranked(task_scores))
            finished += 1
            if progress:
                progress(finished, len(tasks), task_id)

    def rank(plan, last_round: bool) -> int:
        """Rank every batch of ``plan`` (task id → batches); → the actions ranked."""
        left = {task_id: len(plan.get(task_id, ())) for task_id in tasks}
        if last_round:
            finish_ready_tasks(left)  # tasks without a valid action
        work = [b for task_id in tasks for b in plan.get(task_id, ())]
        for b in overlapped(work, [ranking.simulate, ranking.rollout, ranking.score],
                            getattr(pipeline, "in_flight", 2)):
            if b.statuses is not None:
                statuses[b.task_id][b.index] = b.statuses
            for tau_prime, batch_scores in zip(tau_primes, b.scores):
                scores[b.task_id][tau_prime][b.index] = batch_scores
            if record is not None:
                for tau_prime, rollout in ranking.rollouts(b, statuses[b.task_id]):
                    record(tau_prime, rollout)
            left[b.task_id] -= 1
            if release_wire is not None:
                release_wire(b.wire)
            b.release()
            if last_round:
                finish_ready_tasks(left)
        return sum(len(b.index) for b in work)

    def rank_all(todo) -> int:
        ranked_actions = rank({task_id: ranking.batches(task_id, statuses[task_id])
                               for task_id in todo}, last_round=kind != "refine")
        if kind != "refine":
            return ranked_actions
        # the second round: around each task's best-scored actions
        second = {}
        for task_id in todo:
            ones = len(actions[task_id])
            actions[task_id] = refined(task_id, actions[task_id], scores[task_id][tau_primes[-1]],
                                       uniform[len(first):], seed)
            statuses[task_id] = np.concatenate(
                [statuses[task_id], unknown_statuses(task_id, actions[task_id][ones:])])
            for tau_prime in tau_primes:
                scores[task_id][tau_prime] = np.concatenate(
                    [scores[task_id][tau_prime], np.full(len(actions[task_id]) - ones, -np.inf)])
            second[task_id] = ranking.batches(task_id, statuses[task_id], start=ones)
        return ranked_actions + rank(second, last_round=True)

    start = time.perf_counter()
    todo = [task_id for task_id in tasks if task_id not in done]
    try:
        ranked_actions = rank_all(todo)
        partial = False
    except Stopped:
        if not finished:
            raise
        ranked_actions, partial = None, finished < len(tasks)
    elapsed = time.perf_counter() - start
    # OPTIMAL(K) and RAND over the ranked actions: for the cache's, from the whole cache row as
    # `phyre-ros eval` reports them; for sampled ones, from the K simulated here.
    reference = {task_id: cache.statuses_for(task_id) for task_id in tasks} if kind == "cache" \
        else statuses
    return {tau_prime: {
        **ranking_report(asdict(replace(config, tau_prime=tau_prime)), attempts, reference,
                         config.k),
        # a sweep's time is shared by its τ′ values: the rollout is made once, for the largest
        "seconds": elapsed, "actions_scored_per_s": ranked_actions / elapsed
        if elapsed and ranked_actions is not None else None,
        "sweep": tau_primes, **({"partial": True, "tasks_planned": len(tasks)} if partial else {})}
        for tau_prime, attempts in ranked.items()}

def refined(task_id: str, first: np.ndarray, first_scores: np.ndarray, rest: np.ndarray,
            seed: int) -> np.ndarray:
    """The actions of ``refine``: the first round's, then as many valid actions drawn around its
    REFINE_TOP best-scored ones as ``rest`` (the uniform sample's second half) has valid ones, so
    both ways roll out the same number of actions. Each is a best action moved by a Gaussian step
    of REFINE_STEP per coordinate, clipped to [0, 1]; drawn from a generator seeded by ``seed``
    and the task, so a resumed run draws them again. With no valid first-round action, the
    uniform second half."""
    task = load_tasks()[task_id]
    wanted = int(valid_mask(task, rest).sum())
    scored = np.flatnonzero(np.isfinite(first_scores[:len(first)]))
    if not len(scored) or not wanted:
        return np.concatenate([first, rest])
    best = scored[np.argsort(-first_scores[scored], kind="stable")[:REFINE_TOP]]
    rng = np.random.RandomState((seed + zlib.crc32(task_id.encode())) % 2 ** 32)
    children = []
    for _ in range(REFINE_TRIES):
        parents = first[best[rng.randint(len(best), size=wanted)]].astype(np.float64)
        draws = np.clip(parents + rng.normal(0.0, REFINE_STEP, size=parents.shape), 0.0, 1.0)
        draws = draws.astype(np.float32)
        children += list(draws[valid_mask(task, draws)])
        if len(children) >= wanted:
            break
    return np.concatenate([first, np.array(children[:wanted], np.float32).reshape(-1, 3)])


def unknown_statuses(task_id: str, actions: np.ndarray) -> np.ndarray:
    """K statuses of sampled actions before they are simulated: INVALID where the ball does not
    fit or overlaps the scene (judged here, as the simulator judges it), UNKNOWN elsewhere."""
    valid = valid_mask(load_tasks()[task_id], actions)
    return np.where(valid, UNKNOWN, INVALID).astype(np.int8)


def ranking_report(config: dict, attempts: dict[str, list[int]], statuses_by_task: dict,
                   k: int) -> dict:
    """The report of an agent that ranks each task's K actions: AUCCESS and success@10 of its
    ``attempts`` (task id → statuses in order), next to OPTIMAL(K) and RAND (in order) of the same
    tasks' ``statuses_by_task``, and every attempt list, so anyone can recompute the metrics."""
    lists = list(attempts.values())
    statuses = [statuses_by_task[task_id] for task_id in attempts]
    if any((s == UNKNOWN).any() for s in statuses):
        raise RuntimeError("a ranked action was never simulated")  # a bug, never bad input
    return {"config": config, "git_revision": REVISION, "num_tasks": len(lists),
            "auccess": auccess(lists), "success_at_10": success_at(lists, 10),
            "optimal_auccess": auccess([agents.optimal_attempts(s, k) for s in statuses]),
            "rand_auccess": auccess([agents.rand_attempts(s) for s in statuses]),
            "per_template_auccess": per_template(attempts), "attempts": attempts}
