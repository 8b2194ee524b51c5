"""``phyre-ros study``: the seed paper's study at CPU scale for one setup and fold.

It trains every learned model once (resumable: an interrupted run goes on where it stopped), then
runs each agent through the node graph with ``phyre-ros launch`` on the same test tasks, sweeping τ′
where the paper does. Everything lands in one directory that ``phyre-ros report`` turns into the
paper's tables and figures:

  DIR/models/NAME/        checkpoint.pt, config.json, metrics.jsonl   (phyre-ros train)
  DIR/evals/AGENT/        report.json + rollouts.mcap, or tau_prime_N/ for a sweep (phyre-ros launch)
  DIR/study.json          the study's config, git revision and the wall time of every stage
                          (building the training data, each training, each evaluation)
"""
from __future__ import annotations

import json
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from phyre_bench.constants import TAU_PRIME_SWEEP
from phyre_bench.folds import get_fold
from phyre_bench.revision import git_revision
from phyre_bench.taskset import load_tasks
from phyre_learning import dataset, training
from phyre_learning.checkpoints import chosen_checkpoint, load_checkpoint
from phyre_models import ModelSpec, registry
from search_node.search import run_dir

from .graph import LaunchConfig, launch_summary, run_launch

# The study trains every model of the registry once, as its preset says, and these variants:
# run name → (trained model, model arguments that differ from its preset). The paper trains one
# Dec[Joint] per τ′ and evaluates it at that τ′ (Table 1: τ′ = 0 and 10); the preset's one model
# for every τ′ (drawn per batch) is the cheap sweep of Fig. 3.
VARIANTS = {
    "dec_joint_tau0": ("dec_joint", {"tau_prime": 0}),
    "dec_joint_tau10": ("dec_joint", {"tau_prime": 10}),
}


def trained_runs() -> dict[str, tuple[str, dict]]:
    """run name → (trained model, model arguments that differ from its preset)."""
    return {**{name: (name, {}) for name in registry.names("train")}, **VARIANTS}


@dataclass(frozen=True)
class Agent:
    name: str
    fwd: str  # NAME[:CHECKPOINT]; {model} stands for DIR/models/model
    classifier: str
    tau: int  # context frames the forward model reads
    tau_primes: tuple = TAU_PRIME_SWEEP
    k: int | None = None  # actions ranked per task; None: the study's K


AGENTS = (
    # PHYRE's DQN: no forward prediction, the first frame and the action. It is cheap enough to
    # rank 1000 actions, as PHYRE's "1K baselines" do; with the study's K it is compared like for
    # like with the forward-model agents.
    Agent("dqn", "static", "dqn:{dqn}", 1, (0,)),
    Agent("dqn_k1000", "static", "dqn:{dqn}", 1, (0,), k=1000),
    # Dec[Joint] 1f with its own Conv3D-Latent classifier: one model for the whole sweep (Fig. 3)…
    Agent("dec_joint", "dec_joint:{dec_joint}", "conv3d_latent:{dec_joint}", 1),
    # The simulator as forward model with the pixel classifier trained on its frames (Fig. 2).
    Agent("oracle", "oracle", "conv3d_pixel:{conv3d_pixel}", 1),
    # Forward models trained alone, scored by the same pixel classifier (Fig. 3).
    Agent("dec", "dec:{dec}", "conv3d_pixel:{conv3d_pixel}", 3),
    Agent("stn", "stn:{stn}", "conv3d_pixel:{conv3d_pixel}", 3),
    Agent("in", "in:{in}", "conv3d_pixel:{conv3d_pixel}", 3),
    Agent("tx", "tx:{tx}", "conv3d_pixel:{conv3d_pixel}", 3),
    # An object model with the object classifier, on the rolled-out states (latents).
    Agent("in_tx_cls", "in:{in}", "tx_cls:{tx_cls}", 3),
    # … and one trained for each τ′ of Table 1, as the paper does.
    Agent("dec_joint_tau0", "dec_joint:{dec_joint_tau0}", "conv3d_latent:{dec_joint_tau0}", 1, (0,)),
    Agent("dec_joint_tau10", "dec_joint:{dec_joint_tau10}", "conv3d_latent:{dec_joint_tau10}", 1,
          (10,)),
)


@dataclass
class StudyConfig:
    setup: str = "ball_within_template"
    fold: int = 0
    preset: str = "cpu"
    test_tasks: int = 100  # spread evenly over the fold's test templates (0: every test task)
    k: int = 100  # actions ranked per task

    def tasks_per_template(self) -> int:
        """Test tasks per template: within-template folds test 25 templates, cross-template ones 5,
        so the same ``test_tasks`` is 4 per template within and 20 cross."""
        if self.test_tasks <= 0:
            return 0
        test = get_fold(self.setup, self.fold, list(load_tasks())).test
        return max(1, self.test_tasks // len({t.split(":")[0] for t in test}))


RUN = re.compile(r"\{(\w+)\}")  # {run} in an agent's spec: the study's trained run of that name


def needed_models(agents) -> tuple:
    """The trained runs the agents' specs refer to, in order of appearance."""
    return tuple(dict.fromkeys(RUN.findall(" ".join(a.fwd + " " + a.classifier for a in agents))))


def pick_agents(names: str | None) -> tuple:
    if not names:
        return AGENTS
    known = {a.name: a for a in AGENTS}
    unknown = [n for n in names.split(",") if n not in known]
    if unknown:
        raise ValueError(f"unknown agents {unknown}; the study has {', '.join(known)}")
    return tuple(known[n] for n in names.split(","))


def _spec(template: str, models: Path) -> ModelSpec:
    """'dec:{dec}' → dec with DIR/models/dec/best.pt: the step chosen on validation (dev tasks)."""
    return ModelSpec.parse(template.format(**{m: chosen_checkpoint(models / m)
                                              for m in RUN.findall(template)}))


def train_config(run: str, config: StudyConfig) -> training.TrainConfig:
    """The training config of the study's run ``run`` (a ``trained_runs`` name)."""
    model, model_args = trained_runs()[run]
    return training.make_config(registry.learner_class(model), config.setup, config.fold,
                                config.preset, model_args=model_args)


def _evaluated(report: Path, tasks_per_template: int, k: int) -> bool:
    """Whether ``report`` exists and ranked as many tasks and actions as asked (else: run again)."""
    if not report.exists():
        return False
    config = json.loads(report.read_text())["config"]
    return (config["tasks_per_template"], config["k"]) == (tasks_per_template, k)


def _trained(run: Path) -> bool:
    if not (run / "checkpoint.pt").exists():
        return False
    payload = load_checkpoint(run)
    return payload["step"] >= payload["config"]["steps"]


def _evaluate(launch: LaunchConfig) -> None:
    print(launch_summary(launch, run_launch(launch)))


def run_study(config: StudyConfig, out: Path, agents=AGENTS, models=None,
              device: str = "auto") -> dict:
    """Train ``models`` (default: what ``agents`` need) on ``device``, then evaluate ``agents``
    (the graph's nodes run on the CPU)."""
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    models = needed_models(agents) if models is None else models
    log_path = out / "study.json"
    log = json.loads(log_path.read_text()) if log_path.exists() else {"stages": {}}
    log.update(config=asdict(config), git_revision=git_revision())

    def stage(name, work, *args, **kwargs):
        start = time.perf_counter()
        try:
            work(*args, **kwargs)
        finally:  # an interrupted stage (Ctrl-C) still counts the time it ran; resuming adds to it
            log["stages"][name] = log["stages"].get(name, 0.0) + time.perf_counter() - start
            log_path.write_text(json.dumps(log, indent=1))

    untrained = {m: train_config(m, config) for m in models if not _trained(out / "models" / m)}
    for data_config in {c.data_config() for c in untrained.values()}:
        stage(f"training data {data_config.name}", dataset.build, data_config)  # once per set
    for run, run_config in untrained.items():
        stage(f"train {run}", training.train, registry.learner_class(run_config.model),
              run_config, out / "models" / run, device=device)
    per_template = config.tasks_per_template()
    for agent in agents:
        run = out / "evals" / agent.name
        sweep, k = len(agent.tau_primes) > 1, agent.k or config.k
        missing = [t for t in agent.tau_primes
                   if not _evaluated(run_dir(run, t, sweep) / "report.json", per_template, k)]
        if not missing:
            continue
        launch = LaunchConfig(out=run, setup=config.setup, fold=config.fold,
                              tasks_per_template=per_template, k=k, tau=agent.tau,
                              tau_primes=tuple(missing), sweep=sweep,
                              fwd=_spec(agent.fwd, out / "models"),
                              classifier=_spec(agent.classifier, out / "models"))
        stage(f"evaluate {agent.name}", _evaluate, launch)
    log["total_s"] = sum(log["stages"].values())
    log_path.write_text(json.dumps(log, indent=1))
    return log
