"""Task selection on our engine (spec §4.1), with a sequential budget that fits 2 cores.

PHYRE simulated ≥ 10,000 random actions per candidate. We sample a template's fixed action pool in
order and stop as soon as the verdict is clear:

* every solve is re-simulated with the ball moved by ±0.5 px (8 neighbours); it is *stable* when no
  valid neighbour fails (PHYRE's stable mode);
* GOOD_STABLE once 3 stable solves are found (PHYRE also needs ≥ 3 solutions for a final GOOD flag);
  templates that do not require stability (PHYRE's 00020 has no flags at all) skip the stability
  check and accept as GOOD once 3 plain solves are found, so no task is unsolvable;
* TRIVIAL when the 95 % Wilson interval of the stable-solve rate lies above 10 %; NOT TRIVIAL when it
  lies below (only decided for templates that exclude trivial tasks);
* REJECTED when no solve at all turned up in the first half of the budget (or a template's
  ``give_up``), or fewer than 3 (stable) solves in the whole budget: 2,000 valid actions (solve
  rates below about 0.0015 are out of reach, PHYRE's 10,000 were not), 10,000 for templates whose
  grid is too small to find 100 such tasks;
* for templates with the diversity filter, every candidate also sees at least the first 500 pool
  entries, so the diversity filter compares all candidates on the same actions.

A template keeps its first 100 accepted candidates in its shuffled order, or, with the diversity
filter, it accepts up to 150 and then drops tasks that share "problem" actions (actions solving more
than 30 % of the remaining tasks) until 100 remain. A task set under PHYRE's conventions
(``Conventions.phyre_window``, the ``phyre`` set) looks, as PHYRE does, at exactly the first
``max_search`` buildable candidates, and filters for diversity among all of them that pass. Where
fewer than 100 of the window pass here (our engine and budget pass fewer than PHYRE's), the window
grows in candidate order by the candidates still needed at its pass rate, until 100 pass; where the
template's whole grid passes fewer than 100, it keeps every one that passed. A template whose PHYRE
script asks for nothing (``SearchParams.required`` false) takes the first 100
candidates unevaluated. Every evaluated candidate is logged, one JSON line each, so an interrupted
selection resumes where it stopped. Each task set keeps its selection in its own directory
(``taskset.task_set_dir``).
"""
from __future__ import annotations

import gzip
import json
import math
import multiprocessing as mp
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import actions as act
from .batch import worker_signals
from .constants import SCENE_SIZE, SOLVED, TASK_SET
from .creator import Template
from .taskset import TASKSET_VERSION, build_candidate, buildable_candidates, task_set_dir, templates_of
from .world import World, compile_scene, run_world, simulate, valid_mask

TASKS_PER_TEMPLATE = 100
POOL_PER_BUDGET = 3  # pool entries per budgeted action: room for up to 2/3 occluded actions
STABLE_NEEDED = 3
TRIVIAL_SHARE = 0.10
DIVERSITY_PREFIX = 500
DIVERSITY_POOL = 150
PROBLEM_SHARE = 0.30
CHECK_EVERY = 25
ACCEPTED = ("GOOD_STABLE", "GOOD")
UNCHECKED = "UNCHECKED"  # the verdict of a candidate taken without evaluation (required false)
IN_PROGRESS = "in_progress"  # tracked, so a selection resumes in a later session


def selection_dir(task_set: str) -> Path:
    return task_set_dir(task_set) / "selection"


@dataclass
class CandidateStats:
    number: int
    params: dict
    attempts: int = 0  # valid actions simulated
    solves: int = 0
    stable_solves: int = 0
    pool_seen: int = 0  # pool entries looked at (valid or not)
    # the solves that count: stable ones, or all when the template does not require stability
    solved_pool_indices: list = field(default_factory=list)
    verdict: str = ""  # GOOD_STABLE | GOOD | TRIVIAL | REJECTED


def action_pool(template: Template) -> np.ndarray:
    """The template's fixed random action pool (float32, in-scene), seed 1000 + template number.

    Its length is 3 × the template's budget; a longer pool starts with the same actions."""
    size = POOL_PER_BUDGET * template.search.budget
    rng = np.random.RandomState(1000 + int(template.template_id))
    raw = rng.random_sample((size * 2, 3)).astype(np.float32)
    return raw[act.mapping_reasons(raw) == ""][:size]


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def is_stable(task, action) -> bool:
    """A solving action is stable when none of its 8 valid ±0.5 px neighbours fails."""
    centre = act.to_pixels(action)[0]
    scene = compile_scene(task)
    for ball in act.neighbourhood(centre):
        x, y, r = ball
        if not (r <= x <= SCENE_SIZE - r and r <= y <= SCENE_SIZE - r):
            continue
        q = act.quantise(ball[None])
        if act.occludes(q, scene.occluders)[0]:
            continue
        if run_world(World(task, q[0])).status != SOLVED:
            return False
    return True


def evaluate_candidate(template: Template, number: int, params: dict, pool: np.ndarray
                       ) -> CandidateStats:
    task = build_candidate(template, params, f"{template.template_id}:{number:03d}")
    stats = CandidateStats(number, _jsonable(params))
    search = template.search
    valid = valid_mask(task, pool)
    min_seen = DIVERSITY_PREFIX if search.diversify else 0
    for index in range(len(pool)):
        stats.pool_seen = index + 1
        if not valid[index]:
            continue
        stats.attempts += 1
        if simulate(task, pool[index]).status == SOLVED:
            stats.solves += 1
            if not search.require_stable:
                stats.solved_pool_indices.append(index)
            elif is_stable(task, pool[index]):
                stats.stable_solves += 1
                stats.solved_pool_indices.append(index)
        if stats.attempts % CHECK_EVERY == 0 or stats.attempts >= search.budget:
            verdict = _verdict(stats, search)
            if verdict and (verdict not in ACCEPTED or stats.pool_seen >= min_seen):
                stats.verdict = verdict
                return stats
    stats.verdict = _verdict(stats, search) or "REJECTED"
    return stats


def _verdict(stats: CandidateStats, search) -> str:
    low, high = wilson_interval(stats.stable_solves, stats.attempts)
    if search.exclude_trivial and low > TRIVIAL_SHARE:
        return "TRIVIAL"
    trivial_settled = not search.exclude_trivial or high < TRIVIAL_SHARE
    counted = stats.stable_solves if search.require_stable else stats.solves
    if counted >= STABLE_NEEDED and trivial_settled:
        return "GOOD_STABLE" if search.require_stable else "GOOD"
    # Half the budget (or the template's give_up) without a single solve: the rate is too low to
    # reach 3 stable solves.
    if stats.attempts >= (search.give_up or search.budget // 2) and stats.solves == 0:
        return "REJECTED"
    if stats.attempts >= search.budget:
        return "TRIVIAL" if counted >= STABLE_NEEDED else "REJECTED"
    return ""


def _jsonable(params: dict) -> dict:
    return {k: (v if isinstance(v, (str, bool, int)) else float(v)) for k, v in params.items()}


def diverse_subset(accepted: list[CandidateStats], keep: int = TASKS_PER_TEMPLATE
                   ) -> list[CandidateStats]:
    """PHYRE's diversity filter: drop tasks that share actions solving > 30 % of the others."""
    remaining = list(accepted)
    share = PROBLEM_SHARE
    while len(remaining) > keep:
        counts: dict[int, int] = {}
        for s in remaining:
            for i in s.solved_pool_indices:
                counts[i] = counts.get(i, 0) + 1
        problem = {i for i, c in counts.items() if c > share * len(remaining)}
        hits = [len(problem.intersection(s.solved_pool_indices)) for s in remaining]
        if max(hits) == 0:
            share *= 0.75
            if share < 1e-3:  # no shared solutions at all: keep shuffled order
                break
            continue
        remaining.pop(int(np.argmax(hits)))
    return sorted(remaining[:keep], key=lambda s: s.number)


def _worker(job):
    task_set, template_id, number, params = job
    template = templates_of(task_set)[template_id]
    return evaluate_candidate(template, number, params, action_pool(template))


def select_template(template_id: str, workers: int | None = None, progress: bool = True,
                    work_dir: Path | None = None, out_dir: Path | None = None,
                    fresh: bool = False, task_set: str = TASK_SET) -> Path | None:
    """Run or resume selection for one template of ``task_set``; writes out_dir/TTTTT.jsonl.gz
    (default: the task set's selection directory) when done (None when its candidates ran out
    before 100 tasks passed).

    Candidates already logged (in the in-progress log, or in a finished selection file) are not
    evaluated again unless ``fresh``.
    """
    template = templates_of(task_set)[template_id]
    out_dir = out_dir or selection_dir(task_set)
    work_dir = work_dir or out_dir / IN_PROGRESS
    if not template.search.required:
        return _take_unevaluated(template, out_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    log_path = work_dir / f"{template_id}.jsonl"
    out = out_dir / f"{template_id}.jsonl.gz"
    if fresh:
        log_path.unlink(missing_ok=True)
    done = {}
    records = [] if fresh or not out.exists() else read_selection(template_id, out_dir)
    if log_path.exists():
        records += [json.loads(line) for line in log_path.read_text().splitlines()]
    for rec in records:
        rec.pop("selected", None)
        done[rec["number"]] = CandidateStats(**rec)
    phyre_window = template.conventions.phyre_window
    if phyre_window:  # PHYRE's: the window, and all of it when diversifying
        window = template.search.max_search
        stop_at = None if template.search.diversify else TASKS_PER_TEMPLATE
    else:
        stop_at = DIVERSITY_POOL if template.search.diversify else TASKS_PER_TEMPLATE
        window = max(template.search.max_search, 3 * stop_at) * 3
    exhausted = False  # every candidate of the template's grid evaluated
    while True:
        _evaluate_window(task_set, template, window, done, log_path, workers, stop_at, progress)
        accepted = sum(1 for s in done.values() if s.verdict in ACCEPTED)
        if not phyre_window or accepted >= TASKS_PER_TEMPLATE:
            break
        # Our engine (and our 2,000-action budget) passes fewer of PHYRE's window than Box2D did:
        # the window grows, in candidate order, by the candidates still needed at its pass rate.
        exhausted = sum(1 for _ in buildable_candidates(template, window + 1)) <= window
        if exhausted:
            break
        needed = TASKS_PER_TEMPLATE - accepted
        grown = window + math.ceil(needed * len(done) / max(accepted, 1))
        if progress:
            print(f"{template_id}: {accepted} of {TASKS_PER_TEMPLATE} passed in the first "
                  f"{window} candidates; the window grows to {grown}")
        window = grown
    ordered = [done[n] for n in sorted(done)]
    accepted = [s for s in ordered if s.verdict in ACCEPTED]
    # Keep the accepted prefix in candidate order (imap finished candidates in order).
    if template.search.diversify:
        chosen = diverse_subset(accepted if template.conventions.phyre_window
                                else accepted[:DIVERSITY_POOL])
    else:
        chosen = accepted[:TASKS_PER_TEMPLATE]
    if len(chosen) < TASKS_PER_TEMPLATE and not exhausted:
        # Not enough candidates passed: keep the log; the template needs more or easier candidates.
        print(f"{template_id}: only {len(chosen)} of {TASKS_PER_TEMPLATE} tasks passed selection "
              f"after {len(ordered)} candidates; the log stays in {log_path}")
        return None
    if len(chosen) < TASKS_PER_TEMPLATE:
        # PHYRE's grid holds no more candidates: the template keeps every one that passed.
        print(f"{template_id}: every candidate of the grid evaluated ({len(ordered)}); "
              f"{len(chosen)} of {TASKS_PER_TEMPLATE} passed, and the template keeps them all")
    _write_selection(out, ordered, {s.number for s in chosen})
    log_path.unlink(missing_ok=True)
    return out


def _evaluate_window(task_set: str, template: Template, window: int,
                     done: dict[int, CandidateStats], log_path: Path, workers: int | None,
                     stop_at: int | None, progress: bool) -> None:
    """Evaluate, in parallel, the first ``window`` buildable candidates not yet in ``done``, logging
    each as it finishes; stop early once ``stop_at`` candidates are accepted (None: never)."""
    from tqdm import tqdm

    def accepted_count():
        return sum(1 for s in done.values() if s.verdict in ACCEPTED)

    todo = [(task_set, template.template_id, n, p)
            for n, p, _ in buildable_candidates(template, window) if n not in done]
    # The bar counts what ends the evaluation: the window's candidates, or accepted tasks.
    bar = tqdm(total=window if stop_at is None else stop_at,
               initial=window - len(todo) if stop_at is None else accepted_count(),
               desc=f"select {template.template_id}", disable=not progress,
               unit="candidate" if stop_at is None else "task")
    if todo and (stop_at is None or accepted_count() < stop_at):
        with mp.get_context("fork").Pool(workers or mp.cpu_count(), worker_signals) as pool, \
                log_path.open("a") as log:
            for stats in pool.imap(_worker, todo):
                done[stats.number] = stats
                log.write(json.dumps(asdict(stats)) + "\n")
                log.flush()
                if stop_at is None or stats.verdict in ACCEPTED:
                    bar.update(1)
                bar.set_postfix(evaluated=len(done), accepted=accepted_count())
                if stop_at is not None and accepted_count() >= stop_at:
                    pool.terminate()
                    break
    bar.close()


def selection_summary(task_set: str = TASK_SET, out_dir: Path | None = None) -> list[dict]:
    """Per finished template of ``task_set``: its search window, the candidates its selection
    evaluated (more than the window where it grew), how many passed, and how many it selected."""
    rows = []
    out_dir = out_dir or selection_dir(task_set)
    for template_id, template in sorted(templates_of(task_set).items()):
        if not (out_dir / f"{template_id}.jsonl.gz").exists():
            continue
        records = read_selection(template_id, out_dir)
        rows.append({"template": template_id, "window": template.search.max_search,
                     "budget": template.search.budget if template.search.required else 0,
                     "evaluated": sum(r["verdict"] != UNCHECKED for r in records),
                     "passed": sum(r["verdict"] in ACCEPTED for r in records),
                     "selected": sum(r["selected"] for r in records)})
    return rows


def _take_unevaluated(template: Template, out_dir: Path) -> Path:
    """PHYRE's rule for a script that asks for nothing: the window's first 100 candidates."""
    taken = [CandidateStats(n, _jsonable(p), verdict=UNCHECKED)
             for n, p, _ in buildable_candidates(template, TASKS_PER_TEMPLATE)]
    out = out_dir / f"{template.template_id}.jsonl.gz"
    _write_selection(out, taken, {s.number for s in taken})
    return out


def _write_selection(out: Path, ordered: list[CandidateStats], chosen: set[int]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with open_gz_write(out) as f:
        for s in ordered:
            rec = asdict(s)
            rec["selected"] = s.number in chosen
            f.write(json.dumps(rec) + "\n")


def open_gz_write(path: Path):
    """A text gzip writer with a zero timestamp, so equal content gives equal bytes."""
    import io
    return io.TextIOWrapper(gzip.GzipFile(path, "wb", mtime=0), encoding="utf-8")


def read_selection(template_id: str, out_dir: Path | None = None) -> list[dict]:
    """The selection file of ``template_id`` in ``out_dir`` (default: the task set's)."""
    out_dir = out_dir or selection_dir(TASK_SET)
    with gzip.open(out_dir / f"{template_id}.jsonl.gz", "rt") as f:
        return [json.loads(line) for line in f]


def assemble_taskset(task_set: str = TASK_SET, out_dir: Path | None = None,
                     path: Path | None = None) -> dict:
    """Rebuild the selected tasks of every finished template and write the task set's task file
    (data/tasksets/NAME/tasks.json.gz)."""
    templates = templates_of(task_set)
    out_dir = out_dir or selection_dir(task_set)
    path = path or task_set_dir(task_set) / "tasks.json.gz"
    tasks = []
    for template_id in sorted(templates):
        if not (out_dir / f"{template_id}.jsonl.gz").exists():
            continue
        for rec in read_selection(template_id, out_dir):
            if not rec["selected"]:
                continue
            task = build_candidate(templates[template_id], rec["params"],
                                   f"{template_id}:{rec['number']:03d}")
            entry = task.to_dict()
            entry["selection"] = {k: rec[k] for k in ("attempts", "solves", "stable_solves")}
            tasks.append(entry)
    data = {"version": TASKSET_VERSION, "tier": "ball", "tasks": tasks}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open_gz_write(tmp) as f:
        json.dump(data, f, separators=(",", ":"))
    tmp.replace(path)  # readers never see a half-written task file
    return data
