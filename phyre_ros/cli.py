"""The ``phyre-ros`` command line. Every sub-command prints a one-line reason and exits 2 on bad input."""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from pathlib import Path

import numpy as np

from phyre_bench.baselines import EvalConfig, evaluate, write_report
from phyre_bench.cache import SHIPPED_CACHE, ActionCache, build_cache
from phyre_bench.constants import (
    COLOR_NAMES,
    DATA_DIR,
    DEFAULT_TASK_SET,
    STATUS_NAMES,
    TASK_SET,
    TASK_SET_ENV,
    TASK_SETS,
    TAU_PRIME_SWEEP,
)
from phyre_bench.figures import cut
from phyre_bench.folds import NUM_FOLDS, SETUPS, parse_folds
from phyre_bench.render import save_gif, save_png
from phyre_bench.selection import assemble_taskset, select_template, selection_summary
from phyre_bench.taskset import load_tasks, templates_of
from phyre_bench.world import check_action, initial_frame, simulate
from phyre_models import ModelSpec, registry
from search_node.replicas import replica_counts
from search_node.search import action_mode

from .graph import Interrupted, LaunchConfig, ReplayConfig, launch_summary, replay, run_launch
from .launch import NETWORKS
from .offline import fpa_table, plot_fpa
from .report import build_report

# Training (torch) is imported by the commands that train: the others start in a fraction of the
# time and memory.
LIVE_PORT = 8765  # Foxglove's own default
DEVICE_HELP = ("where to train: auto (a GPU if torch sees one, else the CPU; the default), cpu, "
               "cuda or cuda:N")


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


class RegistryHelp(argparse.HelpFormatter):
    """Fills {forward}, {classifier} and {train} in help texts with the registry's model names when
    help is shown: finding the learned models imports torch, which other commands need not."""

    def _get_help_string(self, action):
        text = super()._get_help_string(action)
        if "{" not in text:
            return text
        return text.format(**{role: ", ".join(registry.names(role))
                              for role in ("forward", "classifier", "train")})


class Parser(argparse.ArgumentParser):
    """The CLI's parsers (sub-commands included): their help names the registry's models."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, formatter_class=RegistryHelp, **kwargs)


def _tasks():
    return load_tasks()


def _task(task_id: str):
    tasks = _tasks()
    if task_id not in tasks:
        raise UsageError(f"unknown task {task_id!r} (ids look like 00003:012; "
                         f"`phyre-ros tasks` lists them)")
    return tasks[task_id]


def parse_task_spec(spec: str | None, all_ids: list[str]) -> list[str]:
    """'00003:012,00007' → those task ids and every task of template 00007, in id order."""
    if not spec:
        return list(all_ids)
    chosen = set()
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        matches = [t for t in all_ids if t == item or t.split(":")[0] == item]
        if not matches:
            raise UsageError(f"{item!r} matches no task or template")
        chosen.update(matches)
    return sorted(chosen)


def _action(values):
    a = np.array(values, dtype=np.float64)
    if a.shape != (3,) or not np.isfinite(a).all() or (a < 0).any() or (a > 1).any():
        raise UsageError("an action is three numbers X Y R in [0, 1] (an action inside that "
                         "range whose ball does not fit the scene is INVALID)")
    return a


def cmd_tasks(args):
    tasks = _tasks()
    if args.describe is not None:
        task = _task(args.describe)
        info = {"id": task.task_id, "goal": task.description,
                "objects": [{"index": i, "shape": o.shape, "dynamic": o.dynamic,
                             "color": COLOR_NAMES[o.color], "x": round(o.x, 2), "y": round(o.y, 2),
                             "angle_deg": round(math.degrees(o.angle), 2),
                             "scale": o.scale} for i, o in enumerate(task.objects)]}
        if args.json:
            print(json.dumps(info, indent=1))
        else:
            print(f"{info['id']}: {info['goal']}")
            for o in info["objects"]:
                kind = "dynamic" if o["dynamic"] else "static"
                print(f"  [{o['index']}] {o['color']} {kind} {o['shape']} scale={o['scale']:.3f} "
                      f"at ({o['x']}, {o['y']}) angle {o['angle_deg']}°")
        return
    if args.json:
        print(json.dumps(list(tasks)))
    else:
        print("\n".join(tasks))


def cmd_simulate(args):
    task = _task(args.task)
    result = simulate(task, _action(args.action), frames=bool(args.gif), features=args.json)
    status = STATUS_NAMES[result.status]
    if args.gif and result.frames is not None:
        save_gif(result.frames, args.gif)
    if args.json:
        out = {"task": task.task_id, "status": status,
               "features": [] if result.features is None else result.features.tolist()}
        if result.reason:
            out["reason"] = result.reason
        print(json.dumps(out))
    else:
        print(status + (f" ({result.reason})" if result.reason else ""))


def cmd_render(args):
    task = _task(args.task)
    action = None
    if args.action:
        action = _action(args.action)
        ball, reason = check_action(task, action)
        if ball is None:
            raise UsageError(f"invalid action: {reason}")
    save_png(initial_frame(task, action), args.png)
    print(f"wrote {args.png}")


def cmd_cache_build(args):
    if args.n_actions < 1:
        raise UsageError("--n-actions must be positive")
    ids = parse_task_spec(args.tasks, list(_tasks()))
    out = Path(args.out) if args.out else SHIPPED_CACHE
    # Extending: what the output file or the shipped cache already knows is not simulated again.
    known = next((ActionCache.load(p) for p in (out, SHIPPED_CACHE) if p.exists()), None)
    cache = build_cache(ids, args.n_actions, workers=args.workers, start_from=known)
    cache.save(out)
    print(f"wrote {out}: {len(ids)} tasks × {args.n_actions} actions")


def _load_cache(path):
    return ActionCache.load(path or SHIPPED_CACHE)


def cmd_eval(args):
    seeds = parse_folds(args.folds)
    cache = _load_cache(args.cache)
    config = EvalConfig(args.agent, args.setup, seeds, optimal_n=args.optimal_n,
                        cache=str(args.cache or SHIPPED_CACHE.relative_to(DATA_DIR.parent)))
    report = evaluate(config, cache)
    path = write_report(report, args.out)
    print(f"{args.agent} {args.setup} folds {args.folds}: AUCCESS "
          f"{cut(100 * report['auccess_mean'], 2)} ± {cut(100 * report['auccess_std'], 2)}, success@10 "
          f"{cut(100 * report['success_at_10_mean'], 2)} → {path}")


def cmd_baselines(args):
    """RAND / MEM / OPTIMAL(N) table (×100, mean ± std over folds) for the given setups."""
    seeds = parse_folds(args.folds)
    cache = _load_cache(args.cache)
    rows = []
    for setup in args.setups.split(","):
        for agent in ("rand", "mem", "optimal"):
            config = EvalConfig(agent, setup, seeds, optimal_n=args.optimal_n)
            report = evaluate(config, cache)
            if args.out:
                write_report(report, Path(args.out) / f"{setup}_{agent}")
            name = f"OPTIMAL({args.optimal_n})" if agent == "optimal" else agent.upper()
            rows.append((setup, name, report))
    print("| setup | agent | AUCCESS | success@10 | folds | test tasks/fold |")
    print("|---|---|---|---|---|---|")
    for setup, name, r in rows:
        print(f"| {setup} | {name} | {cut(100 * r['auccess_mean'], 1)} ± {cut(100 * r['auccess_std'], 1)} "
              f"| {cut(100 * r['success_at_10_mean'], 1)} ± {cut(100 * r['success_at_10_std'], 1)} "
              f"| {len(r['folds'])} | {r['folds'][0]['num_tasks']} |")


def cmd_select(args):
    if args.summary:
        print(f"task set {TASK_SET}\n| template | window | budget | evaluated | passed | selected |"
              f"\n|---|---|---|---|---|---|")
        for row in selection_summary(TASK_SET):
            print(f"| {row['template']} | {row['window']} | {row['budget'] or 'none'} | "
                  f"{row['evaluated']} | {row['passed']} | {row['selected']} |")
        return
    templates = templates_of(TASK_SET)
    ids = sorted(templates) if not args.templates else args.templates.split(",")
    for template_id in ids:
        if template_id not in templates:
            raise UsageError(f"unknown template {template_id!r}")
        done = select_template(template_id, workers=args.workers, fresh=args.fresh,
                               task_set=TASK_SET)
        print(f"{template_id}: {done or 'incomplete, still in progress'}")
    data = assemble_taskset(TASK_SET)
    print(f"task set {TASK_SET}: {len(data['tasks'])} tasks")


def _spec(text: str | None) -> ModelSpec | None:
    return ModelSpec.parse(text) if text else None


def cmd_launch(args):
    try:
        tau_primes = TAU_PRIME_SWEEP if args.tau_prime == "sweep" else \
            tuple(int(v) for v in args.tau_prime.split(","))
    except ValueError:
        raise UsageError("--tau-prime takes N, a list N,M,… or 'sweep'") from None
    if args.live is not None and not 0 < args.live < 65536:
        raise UsageError("--live takes a TCP port, 1-65535")
    if args.k < 1 or args.tau < 1 or min(tau_primes) < 0:
        raise UsageError("--k and --tau must be positive and --tau-prime >= 0")
    if not 0 <= args.fold < NUM_FOLDS or args.tasks_per_template < 0:
        raise UsageError(f"--fold must be in 0..{NUM_FOLDS - 1} and --tasks-per-template >= 0 "
                         f"(0: every test task)")
    try:
        action_mode(args.actions)
    except ValueError as err:
        raise UsageError(f"--actions: {err}") from None
    if args.replicas is not None:
        try:
            replica_counts(args.replicas)
        except ValueError as err:
            raise UsageError(f"--replicas: {err}") from None
        if args.domain is None:
            raise UsageError("--replicas needs --domain: the replicas' ROS domain")
    elif args.domain is not None:
        raise UsageError("--domain is the replicas' domain: it goes with --replicas (a graph of "
                         "its own gets a private domain)")
    task_ids = tuple(parse_task_spec(args.tasks, list(_tasks()))) if args.tasks else ()
    config = LaunchConfig(
        out=Path(args.out), setup=args.setup, fold=args.fold,
        tasks_per_template=args.tasks_per_template, task_ids=task_ids, k=args.k,
        actions=args.actions, tau=args.tau,
        tau_primes=tau_primes, sweep=len(set(tau_primes)) > 1, fwd=_spec(args.fwd),
        classifier=_spec(args.classifier),
        **({"graph_config": Path(args.config)} if args.config else {}),
        cache=Path(args.cache) if args.cache else None, all_frames=args.all_frames,
        record_latents=args.record_latents, network=args.network,
        replicas=args.replicas or "", domain=args.domain, replica_wait=args.replica_wait,
        live_port=args.live or 0)
    _warn_if_stale(config.fwd, config.classifier)
    print(launch_summary(config, run_launch(config, _announce_graph)))


def _warn_if_stale(*specs: ModelSpec | None) -> None:
    """One line on stderr for each shipped checkpoint trained on another task set than this run's."""
    from phyre_learning.checkpoints import stale_for
    for checkpoint in sorted({s.checkpoint for s in specs if s is not None and s.checkpoint}):
        reason = stale_for(checkpoint, TASK_SET)
        if reason:
            print(f"warning: {reason}", file=sys.stderr, flush=True)


def _announce_graph(description: dict, path: Path) -> None:
    # Flushed: the line is for someone who reads the output while the run goes on.
    print(f"graph up in ROS domain {description['domain_id']} ({path}); change its models with "
          f"`phyre-ros swap {path.parent} --fwd NAME[:CHECKPOINT]`", flush=True)
    search = next((n for n in description["nodes"] if n["kind"] == "search"), {})
    if search.get("live_port"):
        print(f"live view: open ws://localhost:{search['live_port']} in Foxglove (Open "
              f"connection → Foxglove WebSocket)", flush=True)


def cmd_swap(args):
    from .swap import find_target, swap_models
    changes = {role: ModelSpec.parse(text) for role, text in
               (("fwd", args.fwd), ("classifier", args.classifier)) if text is not None}
    if not changes:
        raise UsageError("nothing to swap: give --fwd NAME[:CHECKPOINT] and/or "
                         "--classifier NAME[:CHECKPOINT]")
    if args.wait <= 0 or args.timeout <= 0:
        raise UsageError("--wait and --timeout must be positive")
    target = find_target(args.graph)
    for served in swap_models(target, changes, args.wait, args.timeout).values():
        print(f"/{served.node} (ROS domain {target.domain_id}) now serves {served.name} "
              f"({served.version})")


def cmd_serve(args):
    from .serve import ServeConfig, ready_line, serve
    from .swap import MAX_DOMAIN_ID
    if not 0 <= args.domain <= MAX_DOMAIN_ID:
        raise UsageError(f"--domain must be in 0..{MAX_DOMAIN_ID}")
    if args.fwd_delay < 0:
        raise UsageError("--fwd-delay is a time in seconds, >= 0")
    config = ServeConfig(args.domain, tuple(k for k in args.nodes.split(",") if k),
                         _spec(args.fwd), _spec(args.classifier), args.network, Path(args.logs),
                         fwd_delay=args.fwd_delay)

    def announce(specs):
        for spec in specs:
            print(ready_line(spec, args.domain), flush=True)
        print("serving until Ctrl-C", flush=True)
    serve(config, announce)


def cmd_fpa(args):
    table = fpa_table(args.log)
    png = Path(args.png) if args.png else Path(args.log).with_name("fpa.png")
    plot_fpa(table, png)
    if args.json:
        print(json.dumps(table))
        return
    print(f"FPA over {table['rollouts']} rollouts with ground truth (mean {cut(table['mean'], 2)} %; "
          f"no motion, the last context frame repeated: {cut(table['no_motion_mean'], 2)} %)")
    print("| second | " + " | ".join(str(i + 1) for i in range(len(table["per_second"]))) + " |")
    print("|---" * (len(table["per_second"]) + 1) + "|")
    print("| FPA % | " + " | ".join(f"{cut(v, 2)}" for v in table["per_second"]) + " |")
    print("\n| template | FPA % |\n|---|---|")
    for t, v in table["per_template"].items():
        print(f"| {t} | {cut(v, 2)} |")
    print(f"plot: {png}")


def cmd_replay(args):
    report = replay(ReplayConfig(log=Path(args.log), out=Path(args.out),
                                 classifier=ModelSpec.parse(args.classifier),
                                 cache=Path(args.cache) if args.cache else None))
    print(f"replayed {report['num_tasks']} tasks through {report['config']['classifier']}: "
          f"AUCCESS {cut(100 * report['auccess'], 2)} (OPTIMAL {cut(100 * report['optimal_auccess'], 2)}, "
          f"RAND {cut(100 * report['rand_auccess'], 2)}) → {Path(args.out) / 'report.json'}")


def _settings(pairs: list[str]) -> dict:
    """['lr=0.01', 'model_args.widths=[16,32,32]'] → {'lr': 0.01, 'model_args': {'widths': [...]}}."""
    out: dict = {}
    for pair in pairs or []:
        key, sep, raw = pair.partition("=")
        if not sep:
            raise UsageError(f"--set wants KEY=VALUE, got {pair!r}")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw  # a plain string
        head, _, rest = key.partition(".")
        if rest:
            out.setdefault(head, {})[rest] = value
        else:
            out[head] = value
    return out


def cmd_train(args):
    from phyre_learning.training import make_config, train
    overrides = _settings(args.set)
    if args.steps is not None:
        overrides["steps"] = args.steps
    learner = registry.learner_class(args.model)
    config = make_config(learner, args.setup, args.fold, args.config, **overrides)
    path = train(learner, config, args.out, workers=args.workers, device=args.device)
    print(f"checkpoint: {path}")


def cmd_data(args):
    from phyre_learning.dataset import DataConfig, build
    config = DataConfig(setup=args.setup, fold=args.fold, resolution=args.resolution,
                        train_tasks=args.train_tasks)
    data = build(config, workers=args.workers)
    print(f"{len(data.actions)} items ({len(data.items(0))} for training) in {data.root}")


def cmd_study(args):
    from .study import StudyConfig, pick_agents, run_study
    config = StudyConfig(setup=args.setup, fold=args.fold, preset=args.config,
                         test_tasks=args.test_tasks, k=args.k)
    log = run_study(config, Path(args.out), pick_agents(args.agents), device=args.device)
    print(f"study done in {cut(log['total_s'] / 3600, 2)} h of stages; `phyre-ros report {args.out} "
          f"--out DIR` makes the tables and figures")


def cmd_paper_study(args):
    from .paper_study import PaperStudyConfig, run_paper_study, write_table
    results = Path(args.results)
    if args.table_only:
        if not write_table(results)["per_fold"]:
            raise UsageError(f"{results} holds no finished unit yet (run `phyre-ros paper-study`)")
    else:
        setups = tuple(s.strip() for s in args.setups.split(","))
        unknown = [s for s in setups if s not in SETUPS]
        if unknown:
            raise UsageError(f"unknown setups {unknown}; known: {', '.join(SETUPS)}")
        config = PaperStudyConfig(setups=setups, folds=tuple(parse_folds(args.folds)), k=args.k,
                                  test_tasks=args.test_tasks)
        run_paper_study(config, Path(args.work), results, device=args.device,
                        keep_data=args.keep_data)
    print((results / "table1.md").read_text())


def cmd_report(args):
    out = Path(args.out)
    summary = build_report([Path(d) for d in args.studies], out, args.cache)
    print((out / "results.md").read_text())
    print(f"{len(summary['studies'])} studies → {out / 'results.md'} and its figures")


def cmd_checkpoints_list(args):
    from phyre_learning.checkpoints import FIRST_TASK_SET, read_manifest
    for name, entry in read_manifest().items():
        trained = entry.get("task_set", FIRST_TASK_SET)
        mark = "" if trained == TASK_SET else f"  (stale: trained on the {trained} set)"
        print(f"{name}: {entry['model']} {entry['setup']} fold {entry['fold']}, task set "
              f"{trained}, {entry['steps']} steps{mark}")


def cmd_checkpoints_ship(args):
    from phyre_learning.checkpoints import ship
    entry = ship(Path(args.run), args.name)
    print(f"checkpoints/{entry['file']}: {entry['model']} {entry['setup']} fold {entry['fold']}, "
          f"{entry['steps']} steps, {cut(entry['bytes'] / 1e6, 1)} MB, metrics {entry['metrics']}")


def build_parser() -> Parser:
    p = Parser(prog="phyre-ros", description=__doc__)
    p.add_argument("--task-set", default=TASK_SET, choices=TASK_SETS,
                   help=f"the task set every command and node works on (default: ${TASK_SET_ENV} "
                        f"or {DEFAULT_TASK_SET}): phyre, tier B rebuilt from PHYRE's task scripts "
                        f"(docs/template_fidelity.md), or spec, written from the spec's "
                        f"descriptions")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("tasks", help="list task ids, or describe one")
    s.add_argument("--json", action="store_true")
    s.add_argument("--describe", metavar="ID")
    s.set_defaults(func=cmd_tasks)

    s = sub.add_parser("simulate", help="simulate one action on one task")
    s.add_argument("--task", required=True)
    s.add_argument("--action", nargs=3, type=float, required=True, metavar=("X", "Y", "R"))
    s.add_argument("--json", action="store_true", help="print status and T×N×14 features")
    s.add_argument("--gif", metavar="FILE", help="write an animated GIF of the rollout (1 fps)")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("render", help="draw a task's initial scene to a PNG")
    s.add_argument("--task", required=True)
    s.add_argument("--action", nargs=3, type=float, metavar=("X", "Y", "R"))
    s.add_argument("--png", required=True)
    s.set_defaults(func=cmd_render)

    s = sub.add_parser("cache", help="the action cache")
    cache_sub = s.add_subparsers(dest="cache_command", required=True)
    b = cache_sub.add_parser("build", help="compute (or extend, or resume) an action cache")
    b.add_argument("--tasks", metavar="SPEC", help="e.g. 00003:012,00007 (default: all tasks)")
    b.add_argument("--n-actions", type=int, default=1000)
    b.add_argument("--out", metavar="FILE", help="default: the task set's cache, "
                   "data/tasksets/NAME/action_cache_1000.npz")
    b.add_argument("--workers", type=int, default=None)
    b.set_defaults(func=cmd_cache_build)

    s = sub.add_parser("eval", help="evaluate one baseline agent over folds")
    s.add_argument("--agent", required=True, choices=("rand", "mem", "optimal"))
    s.add_argument("--setup", required=True, choices=SETUPS)
    s.add_argument("--folds", default="0-9")
    s.add_argument("--out", required=True, metavar="DIR")
    s.add_argument("--optimal-n", type=int, default=1000)
    s.add_argument("--cache", metavar="FILE")
    s.set_defaults(func=cmd_eval)

    s = sub.add_parser("baselines", help="print the RAND / MEM / OPTIMAL table")
    s.add_argument("--setups", default=",".join(SETUPS))
    s.add_argument("--folds", default="0-9")
    s.add_argument("--optimal-n", type=int, default=1000)
    s.add_argument("--cache", metavar="FILE")
    s.add_argument("--out", metavar="DIR", help="also write one report.json per row")
    s.set_defaults(func=cmd_baselines)

    s = sub.add_parser("launch", help="run the node graph on one evaluation")
    s.add_argument("--setup", default="ball_within_template",
                   choices=SETUPS)
    s.add_argument("--fold", type=int, default=0)
    s.add_argument("--tasks-per-template", type=int, default=2, help="0: all test tasks")
    s.add_argument("--tasks", metavar="SPEC", help="an explicit task subset instead, e.g. 00003,00007:012")
    s.add_argument("--k", type=int, default=100, help="actions ranked per task")
    s.add_argument("--actions", default="cache", metavar="cache|uniform:SEED|refine:SEED",
                   help="which K actions: the action cache's first K (default; statuses from the "
                        "cache); K drawn by PHYRE's action generator with SEED (statuses from "
                        "the simulator); or refine: the first half of those, then as many "
                        "rollouts again drawn around the best-scored")
    s.add_argument("--fwd", metavar="NAME[:CHECKPOINT]",
                   help="forward model: {forward} (default: oracle)")
    s.add_argument("--classifier", metavar="NAME[:CHECKPOINT]",
                   help="classifier: {classifier} (default: touch)")
    s.add_argument("--tau", type=int, default=3, help="context frames (s)")
    s.add_argument("--tau-prime", default="10",
                   help=f"predicted seconds: N, a list N,M,… or 'sweep' "
                        f"({','.join(map(str, TAU_PRIME_SWEEP))}), one "
                        "evaluation each in DIR/tau_prime_N/")
    s.add_argument("--config", metavar="YAML", help="graph config (default: configs/graph.yaml)")
    s.add_argument("--cache", metavar="FILE", help="action cache for the search node")
    s.add_argument("--all-frames", action="store_true",
                   help="make and record every rollout's predicted frames, also where the "
                        "classifier reads none (by default the log holds only the FPA "
                        "samples'); needed to replay the log with a pixel classifier")
    s.add_argument("--record-latents", action="store_true",
                   help="record every rollout's latents (needed to replay it with a latent "
                        "classifier such as conv3d_latent)")
    s.add_argument("--network", choices=list(NETWORKS), default="local",
                   help="local (default): the graph is reachable from this host only; subnet: "
                        "also from hosts of this subnet, or those in ROS_STATIC_PEERS, with the "
                        "same ROS domain (docs/node_graph.md)")
    s.add_argument("--replicas", metavar="N|auto|KIND=N,…",
                   help="start only the search, in --domain, and spread its batches over the "
                        "replicas `phyre-ros serve` runs there: wait for N of each kind (auto: "
                        "one; fwd=4,sim=2: per kind), then take every one that joins; a lost "
                        "replica's batches go to another")
    s.add_argument("--domain", type=int, help="the ROS domain of the replicas (with --replicas)")
    s.add_argument("--replica-wait", type=float, default=60.0, metavar="S",
                   help="how long to wait for the replicas (default 60 s)")
    s.add_argument("--live", nargs="?", type=int, const=LIVE_PORT, metavar="PORT",
                   help=f"serve each recorded rollout's picture live to Foxglove on "
                        f"ws://127.0.0.1:PORT (default {LIVE_PORT}) while the run goes on")
    s.add_argument("--out", required=True, metavar="DIR")
    s.set_defaults(func=cmd_launch)

    s = sub.add_parser("serve", help="start node replicas (sim, fwd, classifier) that a search "
                                      "in the same ROS domain can call")
    s.add_argument("--nodes", default="sim,fwd,classifier", metavar="KIND,KIND",
                   help="which replicas: some of sim, fwd, classifier (default: all three)")
    s.add_argument("--fwd", metavar="NAME[:CHECKPOINT]",
                   help="the forward-model replica's model (default: oracle)")
    s.add_argument("--classifier", metavar="NAME[:CHECKPOINT]",
                   help="the classifier replica's model (default: touch)")
    s.add_argument("--domain", type=int, required=True, help="the ROS domain id to join")
    s.add_argument("--network", choices=list(NETWORKS), default="local",
                   help="local (default): reachable from this host only; subnet: from the "
                        "subnet's hosts, or those in ROS_STATIC_PEERS")
    s.add_argument("--logs", default="runs/serve/logs", metavar="DIR", help="the replicas' logs")
    s.add_argument("--fwd-delay", type=float, default=0.0, metavar="S",
                   help="the forward model answers each batch S seconds later, as one on a "
                        "remote accelerator would (for bench/scale_out.py; default 0)")
    s.set_defaults(func=cmd_serve)

    s = sub.add_parser("swap", help="change the forward model or classifier of a running graph")
    s.add_argument("graph", metavar="OUT_OR_DOMAIN",
                   help="the OUT of a running `phyre-ros launch` (its graph.json names the domain "
                        "and nodes), or a ROS domain id (nodes fwd and classifier)")
    s.add_argument("--fwd", metavar="NAME[:CHECKPOINT]", help="forward model: {forward}")
    s.add_argument("--classifier", metavar="NAME[:CHECKPOINT]", help="classifier: {classifier}")
    s.add_argument("--wait", type=float, default=5.0,
                   help="seconds to look for the graph's nodes (default 5)")
    s.add_argument("--timeout", type=float, default=120.0,
                   help="seconds to wait for a node's answer (default 120)")
    s.set_defaults(func=cmd_swap)

    s = sub.add_parser("fpa", help="forward-prediction accuracy of a run's recorded rollouts")
    s.add_argument("log", metavar="LOG.mcap")
    s.add_argument("--json", action="store_true", help="print per-second FPA (percent) as JSON")
    s.add_argument("--png", metavar="FILE", help="plot (default: fpa.png beside the log)")
    s.set_defaults(func=cmd_fpa)

    s = sub.add_parser("replay", help="re-score a run's recorded rollouts through a classifier node")
    s.add_argument("log", metavar="LOG.mcap")
    s.add_argument("--classifier", metavar="NAME[:CHECKPOINT]", default="touch",
                   help="{classifier} (default: touch)")
    s.add_argument("--cache", metavar="FILE")
    s.add_argument("--out", required=True, metavar="DIR")
    s.set_defaults(func=cmd_replay)

    s = sub.add_parser("train", help="train a learned model (checkpoints, resumable)")
    s.add_argument("model", help="one of {train}")
    s.add_argument("--setup", default="ball_within_template",
                   choices=SETUPS)
    s.add_argument("--fold", type=int, default=0)
    s.add_argument("--config", default="cpu", help="preset: cpu (default) or paper")
    s.add_argument("--steps", type=int, help="override the preset's step count")
    s.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a setting, e.g. lr=0.01, model_args.context=3f, "
                        "data.resolution=32 (repeatable)")
    s.add_argument("--workers", type=int, default=None, help="for building the training data")
    s.add_argument("--device", default="auto", help=DEVICE_HELP)
    s.add_argument("--out", required=True, metavar="DIR")
    s.set_defaults(func=cmd_train)

    s = sub.add_parser("data", help="build the shared training data of a setup and fold")
    s.add_argument("--setup", default="ball_within_template",
                   choices=SETUPS)
    s.add_argument("--fold", type=int, default=0)
    s.add_argument("--resolution", type=int, default=64)
    s.add_argument("--train-tasks", type=int, default=0, help="0: every training task")
    s.add_argument("--workers", type=int, default=None)
    s.set_defaults(func=cmd_data)

    s = sub.add_parser("study", help="train every model and evaluate every agent for one fold")
    s.add_argument("--setup", default="ball_within_template",
                   choices=SETUPS)
    s.add_argument("--fold", type=int, default=0)
    s.add_argument("--config", default="cpu", help="training preset: cpu (default) or paper")
    s.add_argument("--test-tasks", type=int, default=100,
                   help="test tasks per agent, spread evenly over the fold's test templates (0: all)")
    s.add_argument("--k", type=int, default=100, help="actions ranked per task")
    s.add_argument("--agents", metavar="A,B", help="only these agents (and the models they need), "
                   "e.g. dqn,dec_joint; default: all")
    s.add_argument("--device", default="auto", help=DEVICE_HELP + " (training only)")
    s.add_argument("--out", required=True, metavar="DIR")
    s.set_defaults(func=cmd_study)

    s = sub.add_parser("paper-study", help="Table 1 at the paper's scale: DQN and Dec[Joint] 1f "
                       "for τ′ = 0 and 10, K = 1,000 on every test task of every fold and setup")
    s.add_argument("--setups", default=",".join(SETUPS))
    s.add_argument("--folds", default="0-9")
    s.add_argument("--k", type=int, default=1000, help="actions ranked per task")
    s.add_argument("--test-tasks", type=int, default=0,
                   help="test tasks per fold, spread over its test templates (0: all, the paper's)")
    s.add_argument("--work", default="runs/paper_study", metavar="DIR",
                   help="training data, checkpoints and logs (not committed; rebuilt by this command)")
    s.add_argument("--results", default="docs/results/paper_study", metavar="DIR",
                   help="each finished unit's reports and Table 1 (small; meant to be committed)")
    s.add_argument("--keep-data", action="store_true",
                   help="keep each unit's training data (2.4 GB a fold) once its unit is done")
    s.add_argument("--table-only", action="store_true",
                   help="run nothing: write Table 1 from the finished units in --results")
    s.add_argument("--device", default="auto", help=DEVICE_HELP + " (training only)")
    s.set_defaults(func=cmd_paper_study)

    s = sub.add_parser("report", help="the paper's tables and figures from study directories")
    s.add_argument("studies", nargs="+", metavar="STUDY_DIR")
    s.add_argument("--cache", metavar="FILE")
    s.add_argument("--out", required=True, metavar="DIR")
    s.set_defaults(func=cmd_report)

    s = sub.add_parser("checkpoints", help="the shipped checkpoints")
    ck_sub = s.add_subparsers(dest="checkpoints_command", required=True)
    b = ck_sub.add_parser("list", help="every shipped checkpoint, marked stale where it was "
                          "trained on another task set than this one")
    b.set_defaults(func=cmd_checkpoints_list)
    b = ck_sub.add_parser("ship", help="copy a finished run's checkpoint into checkpoints/")
    b.add_argument("run", metavar="RUN_DIR")
    b.add_argument("--name", required=True, help="e.g. dec_joint_within_f0")
    b.set_defaults(func=cmd_checkpoints_ship)

    s = sub.add_parser("select", help="(re)run task selection and rebuild the task set's "
                       "data/tasksets/NAME/tasks.json.gz")
    s.add_argument("--templates", help="comma-separated template ids (default: all)")
    s.add_argument("--workers", type=int, default=None)
    s.add_argument("--fresh", action="store_true",
                   help="ignore logged candidates and evaluate everything again")
    s.add_argument("--summary", action="store_true",
                   help="evaluate nothing: print, per finished template, its window, budget and "
                        "how many candidates were evaluated, passed and selected")
    s.set_defaults(func=cmd_select)
    return p


def _interrupt(signum, frame):
    raise KeyboardInterrupt  # SIGTERM ends a command as Ctrl-C does: cleanly


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.task_set not in TASK_SETS:  # from the environment: argparse checks only the option
        parser.error(f"{TASK_SET_ENV}={args.task_set!r} is no task set; known: "
                     f"{', '.join(TASK_SETS)}")
    if args.task_set != TASK_SET:
        # Every module read the task set as it was imported: start again with it set, which the
        # nodes this command launches inherit too.
        os.execve(sys.executable, [sys.executable, "-m", "phyre_ros.cli", *argv],
                  {**os.environ, TASK_SET_ENV: args.task_set})
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        args.func(args)
    except Interrupted as err:
        print(f"phyre-ros {args.command}: {err}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"phyre-ros {args.command}: interrupted", file=sys.stderr)
        return 130
    except (UsageError, ValueError, KeyError, OSError, RuntimeError) as err:
        # OSError: a file or directory that cannot be read or written (TimeoutError is one too)
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"phyre-ros {args.command}: error: {message}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
