"""``phyre-ros report``: the seed paper's tables and figures from ``phyre-ros study`` directories.

Every number comes from the runs' own report.json and rollouts.mcap files, and RAND / MEM / OPTIMAL
are recomputed from the action cache on exactly the tasks the agents were evaluated on:

* Table 1: RAND, MEM, DQN (ranking the study's K actions, and 1000 as PHYRE's baselines do),
  Dec[Joint] 1f at τ′=0 and τ′=10 (a model trained for each, as the paper's, and the one model of
  the sweep); AUCCESS and success@10 per setup;
* AUCCESS vs τ′ of the simulator + pixel classifier (paper Fig. 2) and of every forward model (Fig. 3);
* FPA per rollout second of every forward model, and best AUCCESS vs mean FPA (Fig. 4);
* per-template AUCCESS gain from forward prediction (τ′=10 over τ′=0) against the template's number
  of objects (Figs. 5–6), and each agent's overall gain with a 95 % paired bootstrap interval over
  the test tasks (how large a gain these tasks can resolve).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from phyre_bench import agents
from phyre_bench.baselines import EvalConfig, mem_rankings, per_template
from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.figures import cut, signed_cut
from phyre_bench.folds import get_fold
from phyre_bench.metrics import auccess, success_at
from phyre_bench.taskset import load_tasks

from .offline import fpa_table

# Agents' names in tables and figures, in the order they are shown.
LABELS = {"dqn": "DQN", "dqn_k1000": "DQN", "oracle": "simulator + Conv3D-Pixel",
          "dec_joint_per_tau": "Dec[Joint] 1f, a model per τ′",
          "dec_joint": "Dec[Joint] 1f, one model", "dec": "Dec + Conv3D-Pixel",
          "stn": "STN + Conv3D-Pixel", "in": "IN + Conv3D-Pixel",
          "tx": "Tx + Conv3D-Pixel", "in_tx_cls": "IN + Tx-Cls"}
SETUP_NAMES = {"ball_within_template": "within", "ball_cross_template": "cross"}
# Models trained one per τ′ (as the paper trains its Table 1 Dec[Joint]), shown as one agent over τ′.
PER_TAU = {"dec_joint_per_tau": ("dec_joint_tau0", "dec_joint_tau10")}


def load_runs(study: Path) -> dict:
    """agent → {τ′: report dict (with its directory under "dir")}."""
    runs: dict[str, dict[int, dict]] = {}
    for path in sorted((study / "evals").glob("**/report.json")):
        report = json.loads(path.read_text())
        report["dir"] = path.parent
        runs.setdefault(path.relative_to(study / "evals").parts[0], {})[
            report["config"]["tau_prime"]] = report
    return runs


def merge_per_tau(runs: dict) -> dict:
    """``load_runs``' agents with each PER_TAU group joined into one agent over its τ′ values."""
    for merged, parts in PER_TAU.items():
        found = [runs.pop(part) for part in parts if part in runs]
        if found:
            runs[merged] = {t: report for part in found for t, report in part.items()}
    order = list(LABELS)
    return dict(sorted(runs.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order else 99))


def table_names(runs: dict) -> dict:
    """agent → its name in tables, with the context seconds τ it sees."""
    return {agent: f"{LABELS.get(agent, agent)} (τ = {next(iter(by_tau.values()))['config']['tau']})"
            for agent, by_tau in runs.items()}


def baselines(setup: str, fold: int, task_ids: list[str], cache: ActionCache, k: int) -> dict:
    """RAND, MEM, OPTIMAL(1000) and OPTIMAL(k) attempt lists on ``task_ids`` of this fold: OPTIMAL(k)
    is the cap of every agent that ranks the first k cached actions."""
    split = get_fold(setup, fold, cache.task_ids)
    ranking = mem_rankings(EvalConfig("mem", setup, [fold]), cache, split.train_dev, task_ids)
    return {
        "RAND": {t: agents.rand_attempts(cache.statuses_for(t)) for t in task_ids},
        "MEM": {t: agents.attempts_in_order(cache.statuses_for(t), ranking(t)) for t in task_ids},
        **{f"OPTIMAL({n})": {t: agents.optimal_attempts(cache.statuses_for(t), n) for t in task_ids}
           for n in sorted({k, cache.num_actions})}}


def auccess_and_success(attempts: dict) -> tuple[float, float]:
    lists = list(attempts.values())
    return 100 * auccess(lists), 100 * success_at(lists, 10)


def build_report(studies: list[Path], out: Path, cache_path: str | None = None) -> dict:
    cache = ActionCache.load(cache_path or SHIPPED_CACHE)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"studies": []}
    lines = ["# Results of `phyre-ros report`", ""]
    table1: dict[str, dict[str, tuple]] = {}
    figures = []
    for study in map(Path, studies):
        log = json.loads((study / "study.json").read_text())
        config = log["config"]
        setup, fold = config["setup"], config["fold"]
        runs = merge_per_tau(load_runs(study))
        if not runs:
            raise ValueError(f"{study} holds no evaluations (run `phyre-ros study` first)")
        name = SETUP_NAMES[setup]
        tasks = sorted(next(iter(next(iter(runs.values())).values()))["attempts"])
        rows = {k: auccess_and_success(v)
                for k, v in baselines(setup, fold, tasks, cache, config["k"]).items()}
        for agent in ("dqn", "dqn_k1000"):
            if agent in runs:
                run = runs[agent][0]
                rows[f"DQN (K={run['config']['k']})"] = auccess_and_success(run["attempts"])
        for agent, how in (("dec_joint_per_tau", "a model per τ′"),
                           ("dec_joint", "one model for all τ′")):
            for tau_prime in (0, 10):
                if tau_prime in runs.get(agent, {}):
                    rows[f"Dec[Joint] 1f, τ′={tau_prime} ({how})"] = auccess_and_success(
                        runs[agent][tau_prime]["attempts"])
        for row, values in rows.items():
            table1.setdefault(row, {})[name] = values
        sweeps = {agent: {t: 100 * r["auccess"] for t, r in sorted(by_tau.items())}
                  for agent, by_tau in runs.items() if len(by_tau) > 1}
        fpa = {agent: fpa_table(by_tau[max(by_tau)]["dir"] / "rollouts.mcap")
               for agent, by_tau in runs.items() if max(by_tau) > 0}
        gains = template_gains(runs)
        intervals = {agent: gain_interval(by_tau[0]["attempts"], by_tau[10]["attempts"])
                     for agent, by_tau in runs.items() if 0 in by_tau and 10 in by_tau}
        summary["studies"].append({"dir": str(study), "setup": setup, "fold": fold,
                                   "tasks": len(tasks), "table1": rows, "auccess_vs_tau_prime": sweeps,
                                   "fpa": fpa, "template_gain": gains,
                                   "gain_tau_prime_10": intervals})
        lines += [f"## {name}-template, fold {fold}: {len(tasks)} test tasks, K = "
                  f"{config['k']} ranked actions (`{study}`)", ""]
        names = table_names(runs)
        lines += _sweep_table(sweeps, names) + [""] + _gain_table(intervals, names) + [""]
        lines += _fpa_table(fpa, names) + [""]
        lines += _stage_table(log) + [""]
        cap = f"OPTIMAL({config['k']})"
        figures += plot_study(name, fold, sweeps, fpa, gains, (cap, rows[cap][0]), out)
    lines[2:2] = _table1(table1) + [""]
    lines += ["## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures]
    (out / "results.md").write_text("\n".join(lines) + "\n")
    (out / "results.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary


def _table1(table1: dict) -> list[str]:
    setups = sorted({s for v in table1.values() for s in v}, key=lambda s: s != "within")
    head = "| agent | " + " | ".join(f"AUCCESS {s} | success@10 {s}" for s in setups) + " |"
    lines = ["### Table 1 (analogue of the seed paper's)", "", head,
             "|---" * (1 + 2 * len(setups)) + "|"]
    for row, by_setup in table1.items():
        cells = [f"{cut(by_setup[s][0], 1)} | {cut(by_setup[s][1], 1)}" if s in by_setup else "– | –"
                 for s in setups]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return lines


def _sweep_table(sweeps: dict, names: dict) -> list[str]:
    if not sweeps:
        return []
    taus = sorted({t for v in sweeps.values() for t in v})
    lines = ["AUCCESS vs τ′:", "", "| agent | " + " | ".join(f"τ′={t}" for t in taus) + " |",
             "|---" * (1 + len(taus)) + "|"]
    for agent, values in sweeps.items():
        lines.append(f"| {names[agent]} | " +
                     " | ".join(f"{cut(values[t], 1)}" if t in values else "–" for t in taus) + " |")
    return lines


def _stage_table(log: dict) -> list[str]:
    """Wall time of every stage the study ran (study.json), and their sum."""
    lines = ["Wall time of each stage (`study.json`):", "", "| stage | minutes |", "|---|---|"]
    lines += [f"| {stage} | {cut(seconds / 60, 1)} |" for stage, seconds in log["stages"].items()]
    total = sum(log["stages"].values())
    return lines + [f"| **all stages** | **{cut(total / 60, 1)}** ({cut(total / 3600, 2)} h) |"]


def _fpa_table(fpa: dict, names: dict) -> list[str]:
    if not fpa:
        return []
    seconds = max(len(v["per_second"]) for v in fpa.values())
    lines = ["FPA (%) per predicted second (τ′ = longest run; *no motion*: the last context frame "
             "repeated, on the same rollouts):", "",
             "| model | mean | no motion | " + " | ".join(str(s + 1) for s in range(seconds)) + " |",
             "|---" * (3 + seconds) + "|"]
    for agent, table in fpa.items():
        lines.append(f"| {names[agent]} | {cut(table['mean'], 2)} | "
                     f"{cut(table['no_motion_mean'], 2)} | " +
                     " | ".join(f"{cut(v, 2)}" for v in table["per_second"]) + " |")
    return lines


def gain_interval(before: dict, after: dict, resamples: int = 2000, seed: int = 0
                  ) -> tuple[float, float, float]:
    """AUCCESS gain (×100) of the attempts ``after`` over ``before`` on the same tasks, and its 95 %
    paired bootstrap interval: AUCCESS is a mean over tasks, so tasks are resampled with their pair
    of attempt lists."""
    ids = sorted(before)
    diff = 100 * np.array([auccess([after[t]]) - auccess([before[t]]) for t in ids])
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(ids), (resamples, len(ids)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(diff.mean()), float(low), float(high)


def _gain_table(intervals: dict, names: dict) -> list[str]:
    if not intervals:
        return []
    lines = ["AUCCESS gain of τ′ = 10 over τ′ = 0 (95 % paired bootstrap interval over the test "
             "tasks):", "", "| agent | gain | 95 % interval |", "|---|---|---|"]
    return lines + [f"| {names[agent]} | {signed_cut(gain, 1)} | [{signed_cut(low, 1)}, "
                    f"{signed_cut(high, 1)}] |"
                    for agent, (gain, low, high) in intervals.items()]


def template_gains(runs: dict) -> dict:
    """agent → template → (objects per task, AUCCESS gain of τ′=10 over τ′=0)."""
    tasks = load_tasks()
    out = {}
    for agent, by_tau in runs.items():
        if 0 not in by_tau or 10 not in by_tau:
            continue
        before = per_template(by_tau[0]["attempts"])
        after = per_template(by_tau[10]["attempts"])
        out[agent] = {}
        for template in before:
            ids = [t for t in by_tau[0]["attempts"] if t.startswith(template + ":")]
            objects = float(np.mean([len(tasks[t].objects) for t in ids]))
            out[agent][template] = (objects, 100 * (after[template] - before[template]))
    return out


# Legends right of the axes: the lines of a sweep lie close together and a legend inside hides them.
OUTSIDE = dict(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1))


def plot_study(name: str, fold: int, sweeps: dict, fpa: dict, gains: dict, cap: tuple, out: Path
               ) -> list[Path]:
    """The figures of one study; ``cap``: (label, AUCCESS) of OPTIMAL for the K actions ranked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []

    def save(fig, stem):
        path = out / f"{stem}_{name}_fold{fold}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)

    for stem, agents_shown, title in (
            ("fig2_simulator", ["oracle"], "simulator + pixel classifier"),
            ("fig3_forward_models", [a for a in sweeps if a != "oracle"], "learned forward models")):
        shown = [a for a in agents_shown if a in sweeps]
        if not shown:
            continue
        fig, ax = plt.subplots(figsize=(7, 3.4))
        for agent in shown:
            taus = sorted(sweeps[agent])
            ax.plot(taus, [sweeps[agent][t] for t in taus], marker="o", label=LABELS.get(agent, agent))
        ax.axhline(cap[1], color="gray", ls="--", lw=1, label=cap[0])
        ax.set(xlabel="τ′ (predicted seconds)", ylabel="AUCCESS", title=f"{title} ({name})")
        ax.legend(**OUTSIDE)
        save(fig, stem)
    if fpa:
        fig, (left, right) = plt.subplots(1, 2, figsize=(9, 4.6))
        for agent, table in fpa.items():
            left.plot(range(1, len(table["per_second"]) + 1), table["per_second"], marker=".",
                      label=LABELS.get(agent, agent))
            if agent in sweeps:
                right.scatter(table["mean"], max(sweeps[agent].values()))
                right.annotate(LABELS.get(agent, agent), (table["mean"], max(sweeps[agent].values())),
                               fontsize=7)
        left.set(xlabel="predicted second", ylabel="FPA (%)", title=f"FPA ({name})")
        left.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
        right.set(xlabel="mean FPA (%)", ylabel="best AUCCESS over τ′", title="AUCCESS vs FPA")
        save(fig, "fig4_fpa")
    if gains:
        fig, ax = plt.subplots(figsize=(7, 3.4))
        for agent, by_template in gains.items():
            xs, ys = zip(*by_template.values())
            ax.scatter(xs, ys, label=LABELS.get(agent, agent), s=14)
        ax.axhline(0, color="gray", lw=0.8)
        ax.set(xscale="log", xlabel="objects per task (log)", ylabel="AUCCESS gain τ′=10 over 0",
               title=f"per-template gain ({name})")
        # Plain numbers (2, 3, …, 10, 20) on the log ticks instead of powers of ten; 9, 90 … stay
        # blank so that they do not run into 10, 100.
        plain = matplotlib.ticker.FuncFormatter(
            lambda value, _: "" if f"{value:g}".startswith("9") else f"{value:g}")
        ax.xaxis.set_major_formatter(plain)
        ax.xaxis.set_minor_formatter(plain)
        ax.tick_params(axis="x", which="both", labelsize=9)
        ax.legend(**OUTSIDE)
        save(fig, "fig5_template_gain")
    return paths
