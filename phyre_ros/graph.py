"""``phyre-ros launch``: start the node graph, run one evaluation through it, shut it down."""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import MultiThreadedExecutor

from .launch import Launcher, load_graph_config, wait_until_ready

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "graph.yaml"


def split_spec(spec: str | None) -> dict:
    if not spec:
        return {}
    name, _, checkpoint = spec.partition(":")
    return {"name": name, "checkpoint": checkpoint}


def graph_overrides(fwd: str | None, classifier: str | None) -> dict[str, dict]:
    out: dict[str, dict] = {}
    if fwd:
        f = split_spec(fwd)
        out["fwd"] = {"model": f["name"], "checkpoint": f["checkpoint"]}
    if classifier:
        c = split_spec(classifier)
        out["classifier"] = {"classifier": c["name"], "checkpoint": c["checkpoint"]}
    return out


class Graph:
    """A launched graph plus a client node in the same (private) domain; a context manager."""

    def __init__(self, out_dir: Path, specs, domain_id: int):
        self.out_dir, self.specs, self.domain_id = Path(out_dir), specs, domain_id
        self._parameter_clients: dict = {}

    def __enter__(self):
        # The client joins the graph's private domain; discovery stays on this host.
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.launcher = Launcher(self.out_dir / "logs", self.domain_id)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = rclpy.create_node("phyre_ros_cli", context=self.context)
        self.executor = MultiThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()
        try:
            for spec in self.specs:
                self.launcher.start(spec)
            wait_until_ready(self.node, self.launcher, self.specs)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.launcher.shutdown()
        return False

    def add_node(self, spec) -> None:
        """Start one more node while the graph runs (e.g. a second forward model) and wait for it."""
        self.launcher.start(spec)
        self.specs = list(self.specs) + [spec]
        wait_until_ready(self.node, self.launcher, [spec])

    def set_parameter(self, node_name: str, name: str, value: str) -> None:
        """Set a string parameter of a running node through its set_parameters service."""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        from phyre_ros.ros import call
        # One client per node, kept: a swap in the middle of a run is then one quick round trip,
        # with discovery done by the first call.
        clients = self._parameter_clients
        if node_name not in clients:
            clients[node_name] = self.node.create_client(SetParameters,
                                                         f"/{node_name}/set_parameters")
        value_msg = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        res = call(clients[node_name],
                   SetParameters.Request(parameters=[Parameter(name=name, value=value_msg)]), 30)
        if not res.results[0].successful:
            raise RuntimeError(f"{node_name} refused {name}={value}: {res.results[0].reason}")

    def send_goal(self, goal, on_feedback=None):
        """Start an evaluation; returns the goal handle (``result()`` waits for it)."""
        from rclpy.action import ActionClient

        from phyre_msgs.action import Evaluate
        from phyre_ros.ros import wait_for
        client = ActionClient(self.node, Evaluate, "/search/evaluate")
        if not client.wait_for_server(timeout_sec=60):
            raise RuntimeError("the search node's evaluate action is not available")
        handle = wait_for(client.send_goal_async(
            goal, feedback_callback=(lambda fb: on_feedback(fb.feedback)) if on_feedback else None),
            60)
        if not handle.accepted:
            raise RuntimeError("the search node rejected the evaluation (one runs already?)")
        return handle

    def evaluate(self, goal, on_feedback=None, timeout: float = 3600.0):
        from phyre_ros.ros import wait_for
        handle = self.send_goal(goal, on_feedback)
        result = wait_for(handle.get_result_async(), timeout).result
        if not result.success:
            raise RuntimeError(f"evaluation failed: {result.message}")
        return result


def run_launch(args) -> dict:
    """One evaluation of ``args.tau_primes`` through a running graph: a single τ′ writes DIR/,
    a sweep (``args.sweep``) one goal that writes DIR/tau_prime_N/ for each. Returns the report of
    the largest τ′."""
    import json

    from domain_coordinator import domain_id
    from tqdm import tqdm

    from phyre_msgs.action import Evaluate
    from search_node.search import run_dir
    overrides = graph_overrides(args.fwd, args.classifier)
    if args.cache:
        overrides.setdefault("search", {})["cache"] = str(Path(args.cache).resolve())
    specs = load_graph_config(args.config or DEFAULT_CONFIG, overrides)
    out = Path(args.out).resolve()
    tau_primes = sorted(set(args.tau_primes))
    goal = Evaluate.Goal(setup=args.setup, fold=args.fold, tasks_per_template=args.tasks_per_template,
                         tasks=list(args.task_ids), k=args.k, tau=args.tau,
                         tau_prime=tau_primes[-1], tau_primes=tau_primes if args.sweep else [],
                         out_dir=str(out))
    with domain_id() as domain:
        start = time.perf_counter()
        with Graph(out, specs, domain) as graph:
            bar = tqdm(desc=f"evaluate tau'={','.join(map(str, tau_primes))}", unit="task")

            def feedback(fb):
                bar.total = fb.tasks_total
                bar.n = fb.tasks_done
                bar.set_postfix(task=fb.last_task, fwd=fb.forward_model)
                bar.refresh()
            result = graph.evaluate(goal, feedback)
            bar.close()
        seconds = time.perf_counter() - start
    reports = {t: json.loads((run_dir(out, t, args.sweep) / "report.json").read_text())
               for t in tau_primes}
    report = reports[tau_primes[-1]]
    where = "the given tasks" if args.task_ids else f"{args.setup} fold {args.fold}"
    agent = f"{args.fwd or 'oracle'} + {args.classifier or 'touch'}"
    print(f"{report['num_tasks']} tasks of {where}, K={args.k}, tau={args.tau} ({seconds:.0f} s)")
    print(f"| tau' | {agent} AUCCESS | OPTIMAL({args.k}) | RAND |\n|---|---|---|---|")
    for tau_prime, rep in reports.items():
        print(f"| {tau_prime} | {100 * rep['auccess']:.1f} | {100 * rep['optimal_auccess']:.1f} "
              f"| {100 * rep['rand_auccess']:.1f} |")
    if args.sweep:
        print(f"one run per tau' in {out}/tau_prime_N/, all from one rollout per action")
    print(f"report: {result.report_path}\nrollouts: {result.mcap_path} "
          f"(look at it with `phyre-ros fpa {result.mcap_path}`, the `mcap` CLI, or Foxglove)")
    return report


def replay(args) -> dict:
    """Score every recorded rollout with a classifier node (nothing else runs) → report.json."""
    import json

    import numpy as np
    from domain_coordinator import domain_id

    from phyre_msgs.srv import Score
    from phyre_sim_node.cache import SHIPPED_CACHE, ActionCache
    from search_node.recording import read_metadata

    from . import convert
    from .launch import NodeSpec
    from .offline import read_records, replay_report, write_json
    from .ros import call
    records = list(read_records(args.log))
    if not records:
        raise ValueError(f"{args.log} holds no rollouts")
    search_config = json.loads(read_metadata(args.log, "search_config")["json"])
    cache = ActionCache.load(args.cache or SHIPPED_CACHE)
    c = split_spec(args.classifier)
    spec = NodeSpec("classifier", "classifier", {"classifier": c["name"],
                                                 "checkpoint": c["checkpoint"]})
    out = Path(args.out).resolve()
    scores = np.zeros(len(records), np.float32)
    with domain_id() as domain, Graph(out, [spec], domain) as graph:
        client = graph.node.create_client(Score, "/classifier/score")
        batch = search_config.get("batch", 50)
        for start in range(0, len(records), batch):
            chunk = records[start:start + batch]
            frames = np.stack([np.concatenate([convert.frames_from_msg(r.context),
                                               convert.frames_from_msg(r.predicted)]) for r in chunk])
            latents = [convert.latents_from_msg(r.latents, r.latent_shape) for r in chunk]
            lat, shape = convert.latents_to_msg(None if latents[0] is None else np.stack(latents))
            actions = np.stack([np.asarray(r.action, np.float32) for r in chunk])
            res = call(client, Score.Request(rollouts=len(chunk), frames=convert.frames_to_msg(frames),
                                             latents=lat, latent_shape=shape,
                                             actions=actions.ravel().tolist()), 120)
            if not res.success:
                raise RuntimeError(f"classifier: {res.message}")
            scores[start:start + len(chunk)] = res.scores
    report = replay_report(records, scores, cache, search_config, args.log, args.classifier)
    write_json(report, out / "report.json")
    return report
