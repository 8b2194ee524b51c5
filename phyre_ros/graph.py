"""``phyre-ros launch`` and ``phyre-ros replay`` as library calls: start the node graph, run one
evaluation (or re-score a log) through it, shut it down. Both take a typed config; the CLI only
parses into it and prints what comes back."""
from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from domain_coordinator import domain_id as reserve_domain
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor
from tqdm import tqdm

from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.constants import SCENE_SIZE
from phyre_bench.figures import cut
from phyre_models import ModelSpec
from phyre_models.registry import context_resolution, scores_predicted_frames
from phyre_msgs.action import Evaluate
from phyre_msgs.srv import Score
from ros_glue import convert
from ros_glue.services import CHECKPOINT_ROOTS, call, open_client, wait_for
from search_node.recording import read_metadata
from search_node.search import SearchConfig, run_dir

from .launch import DDS_PROFILES, Launcher, NodeSpec, load_graph_config, ros_environment, wait_until_ready
from .offline import check_replayable, read_records, replay_report, write_json

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "graph.yaml"


@dataclass(frozen=True)
class LaunchConfig:
    """One evaluation through the graph."""

    out: Path
    setup: str = "ball_within_template"
    fold: int = 0
    tasks_per_template: int = 2  # 0: every test task
    task_ids: tuple = ()  # an explicit subset instead of the fold's test tasks
    k: int = 100
    actions: str = "cache"  # or "uniform:SEED" (search_node.search.SearchConfig.actions)
    tau: int = 3
    tau_primes: tuple = (10,)
    sweep: bool = False  # one DIR/tau_prime_N/ per τ′ (also when only some of a sweep's τ′ run)
    fwd: ModelSpec | None = None  # None: the graph config's (the oracle)
    classifier: ModelSpec | None = None  # None: the graph config's (touch)
    graph_config: Path = DEFAULT_CONFIG
    cache: Path | None = None  # the search node's action cache; None: the task set's
    all_frames: bool = False  # make and record every rollout's predicted frames, read or not
    record_latents: bool = False  # record every rollout's latents (to replay a latent classifier)
    network: str = "local"  # or "subnet": reachable from other hosts (launch.NETWORKS)
    # "N" or "auto": start only the search, in ROS domain ``domain``, and spread its batches over
    # the replicas `phyre-ros serve` runs there (search_node.replicas); "": a graph of its own.
    replicas: str = ""
    domain: int | None = None
    replica_wait: float = 60.0  # s the search waits for the replicas before it gives up
    live_port: int = 0  # serve the rollouts' pictures live to Foxglove on 127.0.0.1:PORT (0: no)


@dataclass(frozen=True)
class ReplayConfig:
    """Re-scoring a run's recorded rollouts through a classifier node."""

    log: Path
    out: Path
    classifier: ModelSpec = ModelSpec("touch")
    cache: Path | None = None


@dataclass
class LaunchResult:
    reports: dict  # τ′ → report.json's content
    seconds: float
    report_path: str
    mcap_path: str
    node_cpu_s: dict  # node name → CPU seconds it used during the evaluation
    reference: dict | None = None  # this machine's speed beside the run (``speed_reference``)


def graph_overrides(fwd: ModelSpec | None, classifier: ModelSpec | None) -> dict[str, dict]:
    """Node parameters for ``--fwd`` / ``--classifier``, over the graph config's."""
    out: dict[str, dict] = {}
    if fwd:
        out["fwd"] = {"model": fwd.name, "checkpoint": fwd.checkpoint, **_roots_for(fwd)}
    if classifier:
        out["classifier"] = {"classifier": classifier.name, "checkpoint": classifier.checkpoint,
                             **_roots_for(classifier)}
    return out


def _roots_for(spec: ModelSpec) -> dict:
    """A checkpoint named on the command line may load from where it is: its directory joins the
    node's checkpoint roots (other paths stay confined to them, `ros_glue.services`)."""
    if not spec.checkpoint:
        return {}
    path = Path(spec.checkpoint).resolve()
    where = path if path.is_dir() else path.parent
    return {"checkpoint_roots": os.pathsep.join((CHECKPOINT_ROOTS, str(where)))}


# The parameter that names a node's model, and the node's default for it (fwd_model_node,
# classifier_node).
MODEL_PARAMETER = {"fwd": ("model", "oracle"), "classifier": ("classifier", "touch")}
GRAPH_FILE = "graph.json"  # OUT/graph.json: where a running launch's graph is (phyre-ros swap)


GOAL_PATIENCE_S = 2.0  # how long a goal may stay unanswered before it is sent again
STOP_WAIT_S = 30.0  # how long an interrupted run waits for the search to stop between tasks


class Interrupted(Exception):
    """An evaluation stopped by Ctrl-C or SIGTERM; its message says where it stands."""


@contextlib.contextmanager
def private_domain():
    """A ROS domain id no other graph on this host holds, for the block. domain_coordinator's own
    context manager retries on an OSError raised inside its block, so a run that failed for a
    reason of its own (a read-only OUT, say) would end in "generator didn't stop after throw()";
    here the block's exceptions pass through as they are."""
    reservation = reserve_domain()
    domain = reservation.__enter__()
    try:
        yield domain
    finally:
        reservation.__exit__(None, None, None)


def model_of(spec: NodeSpec) -> ModelSpec:
    """The model a forward-model or classifier node starts with."""
    name, default = MODEL_PARAMETER[spec.kind]
    return ModelSpec(spec.params.get(name, default), spec.params.get("checkpoint", ""))


def describe_graph(specs: list[NodeSpec], domain: int, network: str = "local") -> dict:
    """What OUT/graph.json holds: the domain, the launcher's pid (a file left by a launcher that
    is gone names no graph, even if its domain id is taken again), and every node's name and kind,
    the model of each forward-model and classifier node, and the nodes each search node calls."""
    nodes = []
    for spec in specs:
        entry = {"name": spec.name, "kind": spec.kind}
        if spec.kind in MODEL_PARAMETER:
            entry["model"] = str(model_of(spec))
        if spec.kind == "search":
            entry["forward_model"] = spec.params.get("forward_model", "fwd")
            entry["classifier"] = spec.params.get("classifier", "classifier")
            entry["live_port"] = spec.params.get("live_port", 0)
        nodes.append(entry)
    return {"domain_id": domain, "network": network, "launcher_pid": os.getpid(), "nodes": nodes}


def frames_policy(specs: list[NodeSpec], all_frames: bool) -> None:
    """Set the search node's ``predicted_frames``: "sampled" (only the FPA samples' frames are
    made) when its classifier reads no predicted frames of its forward model, unless
    ``all_frames`` or the graph config says otherwise; its ``record_frames``: "all" with
    ``all_frames`` (else the node's default, the FPA samples'), unless the graph config sets it;
    and its ``context_resolution``: the size its two models work at
    (``registry.context_resolution``), unless the graph config sets it."""
    by_name = {spec.name: spec for spec in specs}
    for search in (s for s in specs if s.kind == "search"):
        fwd = by_name.get(search.params.get("forward_model", "fwd"))
        classifier = by_name.get(search.params.get("classifier", "classifier"))
        models = None if fwd is None or classifier is None else (model_of(fwd), model_of(classifier))
        if "predicted_frames" not in search.params:
            needed = all_frames or models is None or scores_predicted_frames(*models)
            search.params["predicted_frames"] = "all" if needed else "sampled"
        if all_frames:
            search.params.setdefault("record_frames", "all")
        if "context_resolution" not in search.params:
            search.params["context_resolution"] = SCENE_SIZE if models is None else \
                context_resolution(*models)


@contextlib.contextmanager
def client_node(domain: int, name: str, network: str = "local"):
    """A node of this process in a graph's private domain (with the graph's discovery range and
    transports, ``launch.NETWORKS``), spun by an executor on a thread of its own; gone when the
    block ends."""
    env = ros_environment(domain, network)
    settings = ("ROS_AUTOMATIC_DISCOVERY_RANGE", DDS_PROFILES)
    before = {k: os.environ.get(k) for k in settings}
    os.environ.update({k: env[k] for k in settings})  # read as the node's participant is made
    try:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node(name, context=context)
    finally:
        # Put back: processes this one starts later (a serve on another host, say) must not
        # inherit this graph's discovery range and transports as if they were the user's own.
        for key, value in before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    executor = MultiThreadedExecutor(context=context)
    executor.add_node(node)
    spinning = threading.Thread(target=executor.spin, daemon=True)
    spinning.start()
    try:
        yield node
    finally:
        executor.shutdown()
        # Joined before the process may exit: a spin thread still inside rclpy's C++ at exit
        # aborts the process ("terminate called without an active exception").
        spinning.join(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


class Graph:
    """A launched graph plus a client node in the same (private) domain; a context manager."""

    def __init__(self, out_dir: Path, specs, domain_id: int, network: str = "local"):
        self.out_dir, self.specs, self.domain_id = Path(out_dir), specs, domain_id
        self.network = network
        self._parameter_clients: dict = {}

    def __enter__(self):
        # The launcher first: an OUT it cannot write fails here, before any ROS thread runs.
        self.launcher = Launcher(self.out_dir / "logs", self.domain_id, self.network)
        self._client = client_node(self.domain_id, "phyre_ros_cli", self.network)
        self.node = self._client.__enter__()
        try:
            for spec in self.specs:
                self.launcher.start(spec)
            wait_until_ready(self.node, self.launcher, self.specs)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        self._client.__exit__(None, None, None)
        self.launcher.shutdown()
        return False

    def add_node(self, spec) -> None:
        """Start one more node while the graph runs (e.g. a second forward model) and wait for it."""
        self.launcher.start(spec)
        self.specs = list(self.specs) + [spec]
        wait_until_ready(self.node, self.launcher, [spec])

    def set_parameter(self, node_name: str, name: str, value: str | int) -> None:
        """Set a string or integer parameter of a running node through its set_parameters
        service."""
        # One client per node, kept: a swap in the middle of a run is then one quick round trip,
        # with discovery done by the first call.
        clients = self._parameter_clients
        if node_name not in clients:
            clients[node_name] = open_client(self.node, SetParameters,
                                                         f"/{node_name}/set_parameters")
        value_msg = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value) \
            if isinstance(value, int) else \
            ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        res = call(clients[node_name],
                   SetParameters.Request(parameters=[Parameter(name=name, value=value_msg)]), 30)
        if not res.results[0].successful:
            raise RuntimeError(f"{node_name} refused {name}={value}: {res.results[0].reason}")

    def send_goal(self, goal, on_feedback=None, timeout: float = 60.0):
        """Start an evaluation; returns the goal handle (``result()`` waits for it).

        A goal sent to a search node that has just (re)started can be lost, as a service request
        can (``ros_glue.services.call``), and the endpoints of a node that died linger in
        discovery: a goal unanswered for GOAL_PATIENCE_S is sent again, until ``timeout``. Every
        copy stays awaited, since a slow answer may still come: the first accepted one is the
        evaluation, and the search node refuses the others while it runs."""
        client = ActionClient(self.node, Evaluate, "/search/evaluate")
        deadline = time.monotonic() + timeout
        if not client.wait_for_server(timeout_sec=timeout):
            raise RuntimeError("the search node's evaluate action is not available")
        callback = (lambda fb: on_feedback(fb.feedback)) if on_feedback else None
        answered = threading.Event()
        sent = []
        while True:
            sent.append(client.send_goal_async(goal, feedback_callback=callback))
            sent[-1].add_done_callback(lambda _: answered.set())
            while answered.wait(GOAL_PATIENCE_S):
                answered.clear()
                accepted = [f.result() for f in sent if f.done() and f.result().accepted]
                if accepted:
                    return accepted[0]
                if all(f.done() for f in sent):
                    raise RuntimeError("the search node rejected the evaluation (one runs "
                                       "already?)")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the search node did not answer the evaluation goal in "
                                   f"{timeout:.0f} s")

    def evaluate(self, goal, on_feedback=None, timeout: float | None = None):
        """Run one evaluation to its end (or ``timeout`` s). A search node that dies meanwhile is
        restarted by the launcher and sent the same goal again: it resumes from what it recorded
        (``search_node.progress``), so nothing is lost or done twice. Once the launcher gives up
        on it, the run ends with an error, and the same goal again resumes it."""
        search = next(s for s in self.specs if s.kind == "search")
        progress = {}  # the last feedback, for the line an interrupted run ends with

        def feedback(fb):
            progress["done"], progress["total"] = fb.tasks_done, fb.tasks_total
            if on_feedback:
                on_feedback(fb)
        deadline = None if timeout is None else time.monotonic() + timeout
        restarts = self.launcher.restarts.get(search.name, 0)
        handle = self.send_goal(goal, feedback)
        future = handle.get_result_async()
        try:
            while not future.done():
                with contextlib.suppress(TimeoutError):
                    wait_for(future, 0.5)
                if future.done():
                    break
                if search.name not in self.launcher.procs:
                    raise RuntimeError(f"the {search.name} node died during the evaluation and "
                                       f"was not restarted again (see {self.launcher.log_dir}); "
                                       f"the same command again resumes it")
                if self.launcher.restarts.get(search.name, 0) != restarts:
                    # Restarted: the goal died with the old node; the new one resumes it.
                    restarts = self.launcher.restarts.get(search.name, 0)
                    wait_until_ready(self.node, self.launcher, [search])
                    handle = self.send_goal(goal, feedback)
                    future = handle.get_result_async()
                if deadline is not None and time.monotonic() > deadline:
                    raise TimeoutError(f"the evaluation did not end in {timeout:.0f} s")
        except KeyboardInterrupt:
            # Ctrl-C or SIGTERM: the search stops between two tasks, its log closed and
            # summarized and a partial report written; what it finished stays recorded for the
            # same command to resume.
            wait_for(handle.cancel_goal_async(), 10)
            outcome = None
            with contextlib.suppress(TimeoutError):
                outcome = wait_for(future, STOP_WAIT_S)
            partial = outcome.result.report_path if outcome and outcome.result.report_path \
                else ""
            raise Interrupted(f"interrupted after {progress.get('done', 0)} of "
                              f"{progress.get('total', '?')} tasks; the log is in "
                              f"{goal.out_dir}" + (f", a partial report in {partial}"
                                                   if partial else "") +
                              ", and the same command resumes the run") from None
        result = future.result().result
        if not result.success:
            raise RuntimeError(f"evaluation failed: {result.message}")
        return result


# A machine shared with other work runs the same code at different speeds on different days: a
# launch times this before the graph starts and after it stops, so that its wall time can be
# read against the machine's speed of the moment (as bench/rank_speed.py's same-run matmul).
REFERENCE_SIZE = 1024
REFERENCE_WHAT = (f"best of 5 float32 {REFERENCE_SIZE}x{REFERENCE_SIZE} matmuls on one torch "
                  f"thread in the launcher, GFLOP/s, before the graph starts and after it stops")


def speed_reference() -> float:
    # Imported here: only a launch needs torch in the launcher's process.
    from phyre_learning.devices import matmul_gflops
    return matmul_gflops(REFERENCE_SIZE, threads=1)


def run_launch(config: LaunchConfig, on_graph_up=None) -> LaunchResult:
    """One evaluation of ``config.tau_primes`` through a running graph: a single τ′ writes DIR/,
    a sweep one goal that writes DIR/tau_prime_N/ for each. Once the graph is up, DIR/graph.json
    says where it is (``describe_graph``) until the run ends, and ``on_graph_up(description,
    path)`` is called."""
    overrides = graph_overrides(config.fwd, config.classifier)
    if config.cache:
        overrides.setdefault("search", {})["cache"] = str(Path(config.cache).resolve())
    if config.record_latents:
        overrides.setdefault("search", {})["record_latents"] = True
    if config.live_port:
        overrides.setdefault("search", {})["live_port"] = config.live_port
    specs = load_graph_config(config.graph_config, overrides)
    frames_policy(specs, config.all_frames)
    if config.replicas:
        if config.domain is None:
            raise ValueError("--replicas needs --domain: the ROS domain the replicas serve in")
        # Only the search runs here. The replicas' models are `phyre-ros serve`'s: --fwd and
        # --classifier say what they are, for which frames are made and at what size (the
        # graph's own defaults, the oracle and touch, make every frame at full size); the log
        # names what served.
        specs = [s for s in specs if s.kind == "search"]
        for search in specs:
            search.params.update(replicas=config.replicas, replica_wait=config.replica_wait)
    out = Path(config.out).resolve()
    tau_primes = sorted(set(config.tau_primes))
    goal = Evaluate.Goal(setup=config.setup, fold=config.fold,
                         tasks_per_template=config.tasks_per_template, tasks=list(config.task_ids),
                         k=config.k, actions=config.actions, tau=config.tau,
                         tau_prime=tau_primes[-1],
                         tau_primes=tau_primes if config.sweep else [], out_dir=str(out))
    domain_held = contextlib.nullcontext(config.domain) if config.replicas else private_domain()
    matmul_before = speed_reference()
    with domain_held as domain:
        start = time.perf_counter()
        with Graph(out, specs, domain, config.network) as graph, \
                graph_file(out, describe_graph(specs, domain, config.network)) as path:
            if on_graph_up:
                on_graph_up(json.loads(path.read_text()), path)
            bar = None

            def feedback(fb):
                nonlocal bar
                if bar is None:  # the ETA counts only this run's tasks, not resumed ones
                    bar = tqdm(desc=f"evaluate tau'={','.join(map(str, tau_primes))}",
                               unit="task", initial=fb.tasks_resumed, total=fb.tasks_total)
                bar.n = fb.tasks_done
                bar.set_postfix(task=fb.last_task, fwd=fb.forward_model)
                bar.refresh()
            cpu_before = graph.launcher.cpu_seconds()
            result = graph.evaluate(goal, feedback)
            # A node restarted during the evaluation counts from its restart (never below 0).
            node_cpu_s = {name: max(cpu - cpu_before.get(name, 0.0), 0.0)
                          for name, cpu in graph.launcher.cpu_seconds().items()}
            if bar is not None:
                bar.close()
        seconds = time.perf_counter() - start
    reference = {"matmul_gflops_before": matmul_before, "matmul_gflops_after": speed_reference(),
                 "what": REFERENCE_WHAT}
    reports = {}
    for t in tau_primes:  # each report gets the reference beside its timings
        path = run_dir(out, t, config.sweep) / "report.json"
        reports[t] = dict(json.loads(path.read_text()), speed_reference=reference)
        write_json_atomically(reports[t], path)
    return LaunchResult(reports, seconds, result.report_path, result.mcap_path, node_cpu_s,
                        reference)



@contextlib.contextmanager
def graph_file(out: Path, description: dict):
    """OUT/graph.json while the block runs, removed after it (a killed launcher leaves it, with
    its pid, which names it stale)."""
    path = write_json_atomically(description, out / GRAPH_FILE)
    try:
        yield path
    finally:
        path.unlink(missing_ok=True)


def write_json_atomically(obj: dict, path: Path) -> Path:
    """Write ``path`` whole or not at all: ``phyre-ros swap`` may read it at any moment."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    tmp.replace(path)
    return path


def launch_summary(config: LaunchConfig, result: LaunchResult) -> str:
    """What ``phyre-ros launch`` prints: AUCCESS per τ′ next to OPTIMAL(K) and RAND."""
    last = result.reports[max(result.reports)]
    where = "the given tasks" if config.task_ids else f"{config.setup} fold {config.fold}"
    agent = f"{config.fwd or 'oracle'} + {config.classifier or 'touch'}"
    drawn = "" if config.actions == "cache" else f" ({config.actions} actions)"
    lines = [f"{last['num_tasks']} tasks of {where}, K={config.k}{drawn}, tau={config.tau} "
             f"({int(result.seconds)} s)",  # truncated: never rounded up
             f"| tau' | {agent} AUCCESS | OPTIMAL({config.k}) | RAND |\n|---|---|---|---|"]
    lines += [f"| {tau_prime} | {cut(100 * rep['auccess'], 1)} | {cut(100 * rep['optimal_auccess'], 1)} "
              f"| {cut(100 * rep['rand_auccess'], 1)} |" for tau_prime, rep in result.reports.items()]
    if config.sweep:
        lines.append(f"one run per tau' in {Path(config.out).resolve()}/tau_prime_N/, all from one "
                     f"rollout per action")
    if result.node_cpu_s:
        lines.append("CPU time of the nodes during the evaluation: " + ", ".join(
            f"{name} {cut(cpu, 1)} s" for name, cpu in sorted(result.node_cpu_s.items())))
    if result.reference:
        lines.append(f"this machine's speed beside the run (one-thread matmul): "
                     f"{cut(result.reference['matmul_gflops_before'], 1)} GFLOP/s before, "
                     f"{cut(result.reference['matmul_gflops_after'], 1)} after")
    lines.append(f"report: {result.report_path}\nrollouts: {result.mcap_path} (look at it with "
                 f"`phyre-ros fpa {result.mcap_path}`, the `mcap` CLI, or Foxglove)")
    return "\n".join(lines)


def replay(config: ReplayConfig) -> dict:
    """Score every recorded rollout with a classifier node (nothing else runs) → report.json."""
    records = list(read_records(config.log))
    if not records:
        raise ValueError(f"{config.log} holds no rollouts")
    check_replayable(records, config.classifier)
    search_config = json.loads(read_metadata(config.log, "search_config")["json"])
    cache = ActionCache.load(config.cache or SHIPPED_CACHE)
    overrides = graph_overrides(None, config.classifier)["classifier"]
    spec = NodeSpec("classifier", "classifier", overrides)
    out = Path(config.out).resolve()
    scores = np.zeros(len(records), np.float32)
    with private_domain() as domain, Graph(out, [spec], domain) as graph:
        client = open_client(graph.node, Score, "/classifier/score")
        batch = search_config.get("batch", SearchConfig.batch)
        for start in range(0, len(records), batch):
            chunk = records[start:start + batch]
            # Context and predicted frames, or the context alone where the run did not make
            # every rollout's frames (check_replayable let through only a classifier that reads
            # none of them then).
            whole = all(r.predicted.count for r in chunk)
            context = np.stack([convert.frames_from_msg(r.context) for r in chunk])
            predicted = np.stack([convert.frames_from_msg(r.predicted) for r in chunk]) \
                if whole else None
            latents = [convert.latents_from_msg(r.latents, r.latent_shape) for r in chunk]
            actions = np.stack([np.asarray(r.action, np.float32) for r in chunk])
            res = call(client, convert.score_request(
                context, predicted, None if latents[0] is None else np.stack(latents), actions,
                [chunk[0].tau + chunk[0].tau_prime]), 120)
            if not res.success:
                raise RuntimeError(f"classifier: {res.message}")
            scores[start:start + len(chunk)] = res.scores
    report = replay_report(records, scores, cache, search_config, config.log,
                           str(config.classifier))
    write_json(report, out / "report.json")
    return report
