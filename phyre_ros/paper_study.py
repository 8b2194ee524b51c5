"""``phyre-ros paper-study``: the seed paper's Table 1 at the paper's own scale.

Table 1 (§5.2, "Comparison to state of the art") ranks K = 1,000 actions on every test task of 10
folds in both setups, for DQN and for Dec[Joint] 1f trained for τ′ = 0 and for τ′ = 10, and gives
AUCCESS and success@10 as mean ± std over the folds. This runs ``phyre-ros study`` with those agents
for each (setup, fold), one unit after another, with all test tasks and K = 1,000, and keeps what
each finished unit measured in a small directory meant to be committed:

  RESULTS/paper_study.json        the study's config (a later run must ask for the same)
  RESULTS/UNIT/AGENT.json         each agent's report.json (every task's attempts, speeds, revision)
  RESULTS/UNIT/study.json         the unit's config, git revision and wall time of every stage
  RESULTS/UNIT/models.json        each trained model's chosen step, validation metrics and config
  RESULTS/table1.md, table1.json  Table 1 over the units done: mean ± std per setup, every fold
  RESULTS/table1.png              the same as bars, beside the paper's numbers

The work itself (training data, checkpoints, MCAP logs) stays under WORK/UNIT, is not committed and
is rebuilt by the same command. An interrupted run goes on where it stopped: a unit with results is
skipped and ``run_study`` resumes the others stage by stage, training from its last checkpoint.
"""
from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.constants import TASK_SET
from phyre_bench.figures import cut, signed_cut
from phyre_bench.folds import SETUPS

from .report import SETUP_NAMES, auccess_and_success, baselines
from .study import StudyConfig, needed_models, pick_agents, run_study, train_config

# Table 1's learned agents, as `phyre-ros study` names them, and their rows.
AGENT_ROWS = {"dqn": "DQN", "dec_joint_tau0": "Dec[Joint] 1f, τ′ = 0",
              "dec_joint_tau10": "Dec[Joint] 1f, τ′ = 10"}
# The seed paper's Table 1 (PHYRE-B on Box2D): row → setup → (AUCCESS, std, success@10, std).
PAPER = {
    "RAND": {"within": (13.7, 0.5, 7.7, 0.8), "cross": (13.0, 5.0, 6.8, 5.0)},
    "MEM": {"within": (2.4, 0.3, 2.7, 0.5), "cross": (18.5, 5.1, 15.2, 5.9)},
    "DQN": {"within": (77.6, 1.1, 81.4, 1.9), "cross": (36.8, 9.7, 34.5, 10.2)},
    "Dec[Joint] 1f, τ′ = 0": {"within": (76.7, 0.9, 80.7, 1.5), "cross": (40.7, 7.7, 40.1, 8.2)},
    "Dec[Joint] 1f, τ′ = 10": {"within": (80.0, 1.2, 84.1, 1.8), "cross": (40.3, 8.0, 39.2, 8.6)},
}
GAIN = ("dec_joint_tau0", "dec_joint_tau10")  # the gain of forward prediction: second over first


@dataclass(frozen=True)
class PaperStudyConfig:
    setups: tuple = SETUPS
    folds: tuple = tuple(range(10))
    k: int = 1000  # actions ranked per task
    test_tasks: int = 0  # 0: every test task of the fold (the paper's protocol)
    preset: str = "cpu"
    agents: tuple = tuple(AGENT_ROWS)
    task_set: str = TASK_SET

    def units(self) -> list[tuple[str, int]]:
        """(setup, fold) in the order they run: fold by fold, so that an unfinished study has
        folds of both setups."""
        return [(setup, fold) for fold in self.folds for setup in self.setups]

    def same_study(self) -> dict:
        """What every unit of one results directory must share (the folds and setups may grow)."""
        return {k: v for k, v in asdict(self).items() if k not in ("setups", "folds")}


def unit_name(setup: str, fold: int) -> str:
    return f"{SETUP_NAMES[setup]}_f{fold}"


def _check_results_dir(config: PaperStudyConfig, results: Path) -> None:
    path = results / "paper_study.json"
    if path.exists():
        held = json.loads(path.read_text())["study"]
        wanted = json.loads(json.dumps(config.same_study()))  # as stored: tuples become lists
        if held != wanted:
            diff = {k: (held.get(k), v) for k, v in wanted.items() if held.get(k) != v}
            raise ValueError(f"{results} holds a paper study with other settings (held, asked): "
                             f"{diff}; use another --results directory")
    results.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"study": config.same_study()}, indent=1) + "\n")


def _models_summary(models_dir: Path, runs) -> dict:
    """Each trained run's chosen step (best on validation), its validation metrics and config."""
    from phyre_learning.checkpoints import chosen_checkpoint, load_checkpoint
    summary = {}
    for run in runs:
        payload = load_checkpoint(chosen_checkpoint(models_dir / run))
        summary[run] = {"step": payload["step"], "metrics": payload["metrics"],
                        "git_revision": payload["git_revision"], "config": payload["config"]}
    return summary


def _collect(work: Path, results: Path, agents) -> None:
    """Copy a finished unit's small results from its work directory, all at once: a unit whose
    directory exists in RESULTS is finished."""
    partial = results.with_name(results.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for agent in agents:
        shutil.copyfile(work / "evals" / agent.name / "report.json", partial / f"{agent.name}.json")
    shutil.copyfile(work / "study.json", partial / "study.json")
    (partial / "models.json").write_text(json.dumps(
        _models_summary(work / "models", needed_models(agents)), indent=1) + "\n")
    partial.rename(results)


def _drop_training_data(study_config: StudyConfig, runs) -> None:
    """Delete the unit's training data (2.4 GB a fold; rebuilt in minutes when needed again)."""
    from phyre_learning.dataset import DATA_ROOT
    for name in {train_config(run, study_config).data_config().name for run in runs}:
        for root in DATA_ROOT.glob(f"{name}_*"):
            shutil.rmtree(root)


def run_paper_study(config: PaperStudyConfig, work: Path, results: Path, device: str = "auto",
                    keep_data: bool = False, agents=None) -> dict:
    """Run every unit that has no results yet, then write Table 1. ``agents``: the study's agents
    (default: Table 1's); tests pass cheaper ones."""
    work, results = Path(work), Path(results)
    agents = agents or pick_agents(",".join(config.agents))
    _check_results_dir(config, results)
    units = config.units()
    todo = [u for u in units if not (results / unit_name(*u)).exists()]
    print(f"paper study: {len(units) - len(todo)} of {len(units)} units done; running {len(todo)}")
    for n, (setup, fold) in enumerate(todo, start=1):
        name = unit_name(setup, fold)
        print(f"[{n}/{len(todo)}] {name}: {_eta(results, todo[n - 1:])}", flush=True)
        study_config = StudyConfig(setup=setup, fold=fold, preset=config.preset,
                                   test_tasks=config.test_tasks, k=config.k)
        run_study(study_config, work / name, agents, device=device)
        _collect(work / name, results / name, agents)
        if not keep_data:
            _drop_training_data(study_config, needed_models(agents))
    return write_table(results)


def _eta(results: Path, remaining) -> str:
    """The time the remaining units take if each takes what the finished units of its setup took."""
    took: dict[str, list[float]] = {}
    for log in results.glob("*/study.json"):
        study = json.loads(log.read_text())
        took.setdefault(study["config"]["setup"], []).append(study["total_s"])
    if not all(setup in took for setup, _ in remaining):
        return "no finished unit of each setup yet to estimate the rest from"
    hours = sum(np.mean(took[setup]) for setup, _ in remaining) / 3600
    return f"{len(remaining)} units left, about {cut(hours, 1)} h at the finished units' pace"


def read_units(results: Path) -> list[dict]:
    """Every finished unit: setup, fold, its agents' reports and its stage times."""
    units = []
    for log_path in results.glob("*/study.json"):
        unit = log_path.parent
        log = json.loads(log_path.read_text())
        reports = {agent: json.loads((unit / f"{agent}.json").read_text())
                   for agent in AGENT_ROWS if (unit / f"{agent}.json").exists()}
        tasks = {agent: sorted(r["attempts"]) for agent, r in reports.items()}
        if len({tuple(t) for t in tasks.values()}) > 1:
            raise ValueError(f"{unit}: its agents ranked different tasks")
        units.append({"name": unit.name, "setup": log["config"]["setup"],
                      "fold": log["config"]["fold"], "k": log["config"]["k"], "reports": reports,
                      "tasks": next(iter(tasks.values())), "total_s": log["total_s"]})
    return sorted(units, key=lambda u: (SETUPS.index(u["setup"]), u["fold"]))


def unit_rows(unit: dict, cache: ActionCache) -> dict[str, tuple[float, float]]:
    """Table 1's rows for one unit: (AUCCESS, success@10) ×100, the baselines on the same tasks."""
    found = baselines(unit["setup"], unit["fold"], unit["tasks"], cache, unit["k"])
    rows = {row: auccess_and_success(attempts) for row, attempts in found.items()}
    for agent, report in unit["reports"].items():
        rows[AGENT_ROWS[agent]] = auccess_and_success(report["attempts"])
    return rows


def write_table(results: Path) -> dict:
    """Table 1 (mean ± std over the folds done, per setup), every fold's rows, the gain of τ′ = 10
    over τ′ = 0 per fold, and a figure; returns what table1.json holds."""
    results = Path(results)
    if not results.is_dir():
        return {"table1": {}, "per_fold": [], "gain_tau_prime_10": {}}
    cache = ActionCache.load(SHIPPED_CACHE)
    units = read_units(results)
    per_fold = [{"unit": u["name"], "setup": SETUP_NAMES[u["setup"]], "fold": u["fold"],
                 "tasks": len(u["tasks"]), "hours": u["total_s"] / 3600,
                 "rows": unit_rows(u, cache)} for u in units]
    table: dict[str, dict[str, dict]] = {}
    for entry in per_fold:
        for row, values in entry["rows"].items():
            cell = table.setdefault(row, {}).setdefault(entry["setup"], {"folds": [], "values": []})
            cell["folds"].append(entry["fold"])
            cell["values"].append(values)
    for by_setup in table.values():
        for cell in by_setup.values():
            values = np.array(cell["values"])
            cell.update(auccess_mean=float(values[:, 0].mean()), auccess_std=float(values[:, 0].std()),
                        success_mean=float(values[:, 1].mean()), success_std=float(values[:, 1].std()))
    gains = _gains(per_fold)
    summary = {"table1": table, "per_fold": per_fold, "gain_tau_prime_10": gains}
    (results / "table1.json").write_text(json.dumps(summary, indent=1) + "\n")
    (results / "table1.md").write_text("\n".join(_markdown(table, per_fold, gains)) + "\n")
    if table:
        _plot(table, results / "table1.png")
    return summary


def _gains(per_fold: list[dict]) -> dict:
    """setup → per-fold AUCCESS gain of Dec[Joint] τ′ = 10 over τ′ = 0, mean and std."""
    before, after = (AGENT_ROWS[a] for a in GAIN)
    gains: dict[str, dict] = {}
    for entry in per_fold:
        if before in entry["rows"] and after in entry["rows"]:
            gain = entry["rows"][after][0] - entry["rows"][before][0]
            gains.setdefault(entry["setup"], {"folds": [], "gains": []})
            gains[entry["setup"]]["folds"].append(entry["fold"])
            gains[entry["setup"]]["gains"].append(gain)
    for cell in gains.values():
        cell.update(mean=float(np.mean(cell["gains"])), std=float(np.std(cell["gains"])),
                    above_zero=int(np.sum(np.array(cell["gains"]) > 0)))
    return gains


def _pm(mean: float, std: float, folds: int) -> str:
    return f"{cut(mean, 1)} ± {cut(std, 1)}" if folds > 1 else f"{cut(mean, 1)} (1 fold)"


def _markdown(table: dict, per_fold: list[dict], gains: dict) -> list[str]:
    setups = [s for s in ("within", "cross") if any(s in v for v in table.values())]
    folds = {s: sorted({e["fold"] for e in per_fold if e["setup"] == s}) for s in setups}
    lines = ["# Table 1 at the paper's scale (`phyre-ros paper-study`)", "",
             "AUCCESS and success@10 ×100, mean ± std over the folds done (cut, not rounded); "
             "RAND, MEM and OPTIMAL(1000) recomputed from the action cache on the same tasks. "
             "The paper's numbers (PHYRE-B on Box2D) are beside ours.", ""]
    lines += [f"- {s}-template: {len(folds[s])} of 10 folds ({', '.join(map(str, folds[s]))}), "
              f"{', '.join(str(e['tasks']) for e in per_fold if e['setup'] == s)} test tasks"
              for s in setups]
    head = " | ".join(f"AUCCESS {s} | paper | success@10 {s} | paper" for s in setups)
    lines += ["", f"| agent | {head} |", "|---" * (1 + 4 * len(setups)) + "|"]
    for row, by_setup in table.items():
        cells = []
        for s in setups:
            cell, paper = by_setup.get(s), PAPER.get(row, {}).get(s)
            ours = ((_pm(cell["auccess_mean"], cell["auccess_std"], len(cell["folds"])),
                     _pm(cell["success_mean"], cell["success_std"], len(cell["folds"])))
                    if cell else ("–", "–"))
            theirs = (f"{paper[0]} ± {paper[1]}", f"{paper[2]} ± {paper[3]}") if paper else ("–", "–")
            cells += [ours[0], theirs[0], ours[1], theirs[1]]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    if gains:
        lines += ["", "Gain of forward prediction, Dec[Joint] τ′ = 10 over τ′ = 0 (AUCCESS points, "
                  "per fold; the paper: +3.3 within, −0.4 cross):", ""]
        lines += [f"- {s}: {signed_cut(g['mean'], 1)}"
                  + (f" ± {cut(g['std'], 1)}" if len(g["folds"]) > 1 else " (1 fold)")
                  + f", above zero in {g['above_zero']} of {len(g['folds'])} folds "
                  f"({', '.join(signed_cut(x, 1) for x in g['gains'])})" for s, g in gains.items()]
    rows = list(table)
    lines += ["", "Every fold (AUCCESS ×100; hours: the unit's recorded stages, training included):",
              "", "| setup | fold | tasks | " + " | ".join(rows) + " | hours |",
              "|---" * (4 + len(rows)) + "|"]
    for e in per_fold:
        lines.append(f"| {e['setup']} | {e['fold']} | {e['tasks']} | " +
                     " | ".join(cut(e["rows"][r][0], 1) if r in e["rows"] else "–" for r in rows)
                     + f" | {cut(e['hours'], 2)} |")
    return lines


def _plot(table: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    setups = [s for s in ("within", "cross") if any(s in v for v in table.values())]
    fig, axes = plt.subplots(1, len(setups), figsize=(5.2 * len(setups), 3.8), squeeze=False)
    rows = list(table)
    for ax, setup in zip(axes[0], setups):
        xs = np.arange(len(rows))
        means = [table[r][setup]["auccess_mean"] if setup in table[r] else np.nan for r in rows]
        stds = [table[r][setup]["auccess_std"] if setup in table[r] else 0 for r in rows]
        folds = max(len(table[r][setup]["folds"]) for r in rows if setup in table[r])
        ax.bar(xs, means, yerr=stds if folds > 1 else None, capsize=3, color="tab:blue",
               label=f"ours ({folds} fold{'s' if folds > 1 else ''})")
        paper = [PAPER.get(r, {}).get(setup, (np.nan,))[0] for r in rows]
        ax.scatter(xs, paper, marker="_", s=300, color="black", zorder=3, label="paper (Box2D)")
        ax.set_xticks(xs, [r.replace("Dec[Joint] 1f, ", "Dec[Joint]\n") for r in rows],
                      fontsize=7)
        ax.set(ylabel="AUCCESS", ylim=(0, 100), title=f"{setup}-template")
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)

