"""ROS 2 adapter of the search: the ``~/evaluate`` action runs ``search.run_sweep`` (one τ′, or a
sweep from one rollout per action) with a pipeline of service calls (sim → forward model →
classifier) and records every rollout to MCAP, one log per τ′. An evaluation into a directory that
holds an unfinished one of the same config resumes it (``progress.py``).

Action
  ~/evaluate (phyre_msgs/action/Evaluate)  feedback per task, cancel between tasks
Parameters
  simulator, forward_model, classifier (str): the nodes to call. ``forward_model`` may change while an
    evaluation runs: every batch goes, whole, to the node named at its start.
  cache (str), batch (int), gt_samples (int), service_timeout (float, s),
  record_latents (bool): also record each rollout's latents (needed to replay latent classifiers)
  predicted_frames (str): "all" (every rollout's predicted frames are made) or "sampled" (only
    those of the FPA samples, for classifiers that read latents or the first frame)
  record_frames (str): "sampled" (the log holds the predicted frames of the FPA samples) or "all"
    (of every rollout whose frames were made: what a replay through a frame classifier needs)
  context_resolution (int): side in px of the context frames (256, or the smaller size that the
    models read; predictions come back at it)
  record_images (bool, default true): beside each rollout whose predicted frames the log holds,
    record a PNG of it (context, prediction, truth) and a line naming it, for viewers (Foxglove)
  live_port (int, default 0: none): also serve those pictures and lines live to Foxglove, on
    ws://127.0.0.1:PORT (``live.py``)
  context_encoding (str): how the context frames of Rollout requests travel, "zstd" (the
    default) or "raw" (for a forward model that cannot decompress zstd; set it before pointing
    forward_model at such a node)
  replicas (str): "" (call the three nodes named above), or "N" / "auto" / "fwd=8,sim=1": spread
    the batches over the replicas in the domain (``phyre-ros serve``'s nodes ``sim_*``, ``fwd_*``,
    ``classifier_*``, found by name as they join), waiting up to ``replica_wait`` s for N of each
    kind (auto, or a kind not named: one; ``replicas.replica_counts``). A replica that does not
    answer a batch within ``service_timeout`` s is lost for the run and its batch goes to another
    (``replicas.py``); with none of a kind left the evaluation stops, resumable. The log records
    which nodes served each rollout.
"""
from __future__ import annotations

import fcntl
import json
import threading
import time
import traceback
from dataclasses import asdict, replace

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CompressedImage
from std_msgs.msg import String

from phyre_bench.batch import context_states
from phyre_bench.cache import SHIPPED_CACHE, ActionCache
from phyre_bench.constants import SCENE_SIZE
from phyre_bench.render import rollout_png
from phyre_models.interfaces import NO_STATES
from phyre_msgs.action import Evaluate
from phyre_msgs.msg import RolloutRecord
from phyre_msgs.srv import Rollout, Score, Simulate
from ros_glue import convert, latent_blocks
from ros_glue.latent_blocks import SearchBlocks
from ros_glue.services import ServiceTiming, call, open_client, run_node

from .overlap import end_turn, wait_turn
from .progress import ProgressLog, to_resume
from .recording import (
    IMAGE_TOPIC,
    IMAGE_TYPE,
    INFO_TOPIC,
    INFO_TYPE,
    RECORD_TYPE,
    ROLLOUT_TOPIC,
    McapRecorder,
    rollout_label,
)
from .replicas import ROLE_OF_KIND, ReplicaLost, Replicas, replica_counts, replicas_among
from .search import SearchConfig, Stopped, check_config, checked_out_dir, run_dir, run_sweep

PARTIAL_REPORT = "partial.json"  # the report of the tasks a cancelled evaluation finished
REPLICA_DISCOVERY_S = 0.5  # how often the search looks for replicas that joined


class GraphPipeline:
    """The search pipeline over ROS services; one client per (service, node name).

    A Rollout request carries the context's object states (the simulator gives them with the
    frames, in the same call) while the forward model's answers say it reads them, and from the
    first batch on until an answer says it reads none: making them cost the simulator 22 to 58 %
    more for the 1-frame contexts of 100 actions (README). An object model swapped in mid-run refuses a batch
    simulated without them (``NO_STATES``): its states are simulated then, the batch sent again,
    and later batches carry them.

    It ``passes_messages``: a batch's context frames go on to the forward model and the
    classifier in the message the simulator sent them in, and the forward model's predicted
    frames and latents to the classifier in its own, never decoded and encoded again (a batch of
    50 oracle rollouts is 42 MB of frames). The search decodes the predicted frames only where it
    records them (``decode``)."""

    names_servers = True
    passes_messages = True

    def __init__(self, node: "SearchNode", replicas: dict[str, Replicas] | None = None):
        self.node = node
        self.replicas = replicas  # role → its replicas; None: the nodes the role parameters name
        # Batches under way per stage: two per node, so none waits for the round trip between two
        self.in_flight = 2 if replicas is None else max(2, *(r.capacity for r in replicas.values()))
        self._clients: dict[str, object] = {}
        # The stages call from threads of their own; rclpy's node is not safe for creating
        # clients from several threads at once (it crashes).
        self._clients_lock = threading.Lock()
        self.classifier_name = ""  # as the classifier node reports it
        self._timings: dict[str, ServiceTiming] = {}  # per service: how long its answers take
        self.batches_in_shared_memory = 0  # whose latents came in a block (latent_blocks.py)
        self.reads_states = True  # as the forward model's last answer said (any model may serve)
        self.requests_with_object_states = 0  # Rollout requests that carried them (a batch of a
        # model without latents whose first request asked for some frames sends a second)
        self._counts_lock = threading.Lock()  # the stage threads count them

    def _call(self, srv_type, role: str, service: str, request, served: dict | None = None):
        """Send ``request`` to ``/NODE/service``, NODE the search's parameter ``role`` (as it is
        now) or, with replicas, one of the role's replicas, and wait for the answer; ``served``
        gets NODE under ``role``. Two batches of a stage are under way at once, yet their
        requests reach the nodes in batch order, each sent to the node ``role`` named when the
        earlier one was sent or later (``overlap.wait_turn``): a swap in a node or of the node
        lands between two batches once, and the log's models change once per swap. (A batch's
        second request, for all frames of a model without latents, has no turn.)"""
        wait_turn()
        timeout = self.node.get_parameter("service_timeout").value
        if self.replicas is None:
            node = self.node.get_parameter(role).value
            response = self._send(srv_type, f"/{node}/{service}", request, timeout)
        else:
            def send(name):
                try:
                    return self._send(srv_type, f"/{name}/{service}", request, timeout)
                except TimeoutError as err:  # no answer by the deadline: a dead or hung replica
                    raise ReplicaLost(str(err)) from None
            response, node = self.replicas[role].call(send)
        if served is not None:
            served[role] = node
        if not response.success:
            raise RuntimeError(f"/{node}/{service}: {response.message}")
        return response

    def _send(self, srv_type, name: str, request, timeout: float):
        with self._clients_lock:
            client = self._clients.get(name)
            if client is None:
                client = self._clients[name] = open_client(
                    self.node, srv_type, name, callback_group=self.node.group)
                self._timings[name] = ServiceTiming()
        return call(client, request, timeout, timing=self._timings[name], on_sent=end_turn)

    def simulate(self, task_id, actions, frames, resolution=SCENE_SIZE, to_end=False,
                 states=False, served=None, wire=None):
        # The cache's actions have their statuses there: the frames are then all the search needs.
        req = Simulate.Request(task_id=task_id, actions=convert.actions_to_msg(actions), frames=frames,
                               frames_only=not to_end, resolution=resolution,
                               need_features=states)
        res = self._call(Simulate, "simulator", "simulate", req, served)
        if wire is not None:
            wire["context"] = res.frames
            if len(res.frame_bytes):  # each action's own Zstandard frame, logged as it came
                wire["context_rows"] = convert.row_msgs(res.frames, res.frame_bytes)
        out = (np.array(res.statuses, np.int8),
               convert.frames_from_msg(res.frames, (len(actions), frames)))
        if not states:
            return out
        if wire is not None and all(f.count == frames for f in res.features):
            # Each action's states cover the whole context, as the Rollout request wants them:
            # they go on in their messages (the search itself reads no states).
            wire["states"] = res.features
            return out + (None,)
        # unpadded per action (a run may go on past the context, or stop early): the first
        # frames seconds, padded like the frames
        return out + (context_states([convert.states_from_msg(f) for f in res.features], frames),)

    def rollout(self, task_id, actions, context, tau_prime, frames_for=None, states=None,
                served=None, wire=None, decode=True):
        encoding = self.node.get_parameter("context_encoding").value
        sent = (wire or {}).get("context")
        req = Rollout.Request(task_id=task_id, actions=convert.actions_to_msg(actions),
                              context=sent if sent is not None and sent.encoding == encoding
                              else convert.frames_to_msg(context, encoding),
                              tau_prime=tau_prime,
                              only_frames_for=frames_for is not None,
                              frames_for=[] if frames_for is None else np.asarray(frames_for).tolist(),
                              states=(wire or {}).get("states", []) if states is None
                              else [convert.states_to_msg(s) for s in states],
                              latents_shm_prefix=self.node.blocks.prefix)
        try:
            res = self._call(Rollout, "forward_model", "rollout", req, served)
        except RuntimeError as err:
            if len(req.states) or NO_STATES not in str(err):
                raise
            self.reads_states = True  # an object model was swapped in: later batches carry them
            req.states = self._context_states(task_id, actions, context)
            res = self._call(Rollout, "forward_model", "rollout", req, served)
        self.reads_states = res.reads_states
        if len(req.states):
            with self._counts_lock:
                self.requests_with_object_states += 1
        rows = len(actions) if frames_for is None else len(frames_for)
        if wire is not None:
            wire.pop("predicted", None)  # a batch's second rollout replaces its first
            _release_block(wire.pop("latents", None))
            if frames_for is None:  # every rollout's frames: the classifier may read them
                wire["predicted"] = res.predicted
            wire["latents"] = (res.latents, res.latent_shape, res.latents_shm)
        if res.latents_shm:
            with self._counts_lock:
                self.batches_in_shared_memory += 1
        predicted = convert.frames_from_msg(res.predicted, (rows, tau_prime)) if decode else None
        return predicted, convert.latents_of(res), res.model, res.model_version

    def _context_states(self, task_id, actions, context) -> list:
        """The object states of a batch simulated without them, as a Rollout request holds them."""
        wire = {}
        _, _, states = self.simulate(task_id, actions, context.shape[1], context.shape[-1],
                                     states=True, wire=wire)
        return wire["states"] if states is None else [convert.states_to_msg(s) for s in states]

    def score(self, context, predicted, latents, actions, lengths, served=None, wire=None):
        wire = wire or {}
        # Every rollout's predicted frames, where they were made, go on in their message
        request = convert.score_request(wire.get("context", context),
                                        wire.get("predicted", predicted),
                                        wire.get("latents", latents), actions, lengths)
        try:
            res = self._call(Score, "classifier", "score", request, served)
        except RuntimeError as err:
            if not request.latents_shm or latent_blocks.NOT_HERE not in str(err):
                raise
            # a classifier on another host: this batch's latents go in the message
            request.latents, request.latent_shape = convert.latents_to_msg(latents)
            request.latents_shm = ""
            res = self._call(Score, "classifier", "score", request, served)
        self.classifier_name = res.classifier
        return np.array(res.scores, np.float32).reshape(len(lengths), len(actions))

    def release(self, wire: dict) -> None:
        """A batch is scored and recorded: nothing reads its latents' block any more."""
        _release_block(wire.get("latents"))


def _release_block(latents_on_wire) -> None:
    """Release the shared-memory block of a batch's (values, shape, block) latents, if any."""
    if latents_on_wire is not None:
        latent_blocks.release_block(latents_on_wire[2])


def task_of(type_name: str, cdr: bytes) -> str:
    """The task a message of the log belongs to."""
    if type_name == IMAGE_TYPE:
        return deserialize_message(cdr, CompressedImage).header.frame_id
    if type_name == INFO_TYPE:
        return deserialize_message(cdr, String).data.split()[0]
    return deserialize_message(cdr, RolloutRecord).task_id


def record_rollout(recorder, rollout, cdr: bytes, images: bool, live=None) -> None:
    """Write a rollout's record (``cdr``) into the log and, where the record holds predicted
    frames, its picture: beside it in the log (``images``, the search's ``record_images``) and on
    the live view (``live``, a ``LiveView``)."""
    stamp = time.time_ns()
    recorder.write(ROLLOUT_TOPIC, RECORD_TYPE, cdr, stamp)
    if rollout.predicted is None or not (images or live):
        return
    png, label = rollout_png(rollout.context, rollout.predicted, rollout.gt_frames), \
        rollout_label(deserialize_message(cdr, RolloutRecord))
    if images:
        image, info = convert.rollout_view_msgs(
            png, label, rollout.task_id, Time(sec=stamp // 10 ** 9, nanosec=stamp % 10 ** 9))
        recorder.write(IMAGE_TOPIC, IMAGE_TYPE, serialize_message(image), stamp)
        recorder.write(INFO_TOPIC, INFO_TYPE, serialize_message(info), stamp)
    if live:
        live.show(png, label, rollout.task_id, stamp)


def record_cdr(rollout, config: SearchConfig, classifier: str) -> bytes:
    """The rollout's serialized RolloutRecord, as the log stores it."""
    return convert.rollout_record_cdr(
        task_id=rollout.task_id, action=rollout.action, model=rollout.model,
        model_version=rollout.model_version, classifier=classifier, tau=config.tau,
        tau_prime=config.tau_prime,
        context=rollout.context_wire if rollout.context_wire is not None
        else convert.frames_to_msg(rollout.context),
        # None: not made or not recorded (a rollout FPA skips)
        predicted=None if rollout.predicted is None else convert.frames_to_msg(rollout.predicted),
        latents=rollout.latents, score=rollout.score, gt_status=rollout.gt_status,
        gt_frames=None if rollout.gt_frames is None else convert.frames_to_msg(rollout.gt_frames),
        simulate_ms=rollout.timings_ms["simulate"], rollout_ms=rollout.timings_ms["rollout"],
        score_ms=rollout.timings_ms["score"],
        simulator_node=rollout.served_by.get("simulator", ""),
        forward_model_node=rollout.served_by.get("forward_model", ""),
        classifier_node=rollout.served_by.get("classifier", ""))


class SearchNode(Node):
    def __init__(self):
        super().__init__("search")
        self.declare_parameter("simulator", "sim")
        self.declare_parameter("forward_model", "fwd")
        self.declare_parameter("classifier", "classifier")
        self.declare_parameter("cache", str(SHIPPED_CACHE))
        self.declare_parameter("batch", SearchConfig.batch)
        self.declare_parameter("gt_samples", 4)
        self.declare_parameter("record_latents", False)
        self.declare_parameter("predicted_frames", "all")
        self.declare_parameter("record_frames", "sampled")
        self.declare_parameter("context_resolution", SCENE_SIZE)
        # How the context frames of Rollout requests travel: "zstd" (the default) or "raw", for
        # a forward model that cannot decompress zstd (examples/my_forward_model)
        self.declare_parameter("context_encoding", "zstd")
        self.declare_parameter("service_timeout", 60.0)
        self.declare_parameter("record_images", True)
        self.declare_parameter("live_port", 0)
        self.declare_parameter("replicas", "")
        self.declare_parameter("replica_wait", 60.0)
        self.group = ReentrantCallbackGroup()
        self._replica_sets: dict[str, Replicas] | None = None  # the evaluation's, while it runs
        self.create_timer(REPLICA_DISCOVERY_S, self._discover, callback_group=self.group)
        self.cache = ActionCache.load(self.get_parameter("cache").value)
        self.live = None  # the Foxglove live view, when live_port asks for one
        port = self.get_parameter("live_port").value
        if port:
            from .live import LiveView
            self.live = LiveView(port)
            self.get_logger().info(f"live view on ws://127.0.0.1:{self.live.port} (Foxglove)")
        self._busy = threading.Lock()
        self.blocks = SearchBlocks()  # shared-memory latents from forward models on this host
        self.server = ActionServer(self, Evaluate, "~/evaluate", self.execute,
                                   goal_callback=self.on_goal,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT,
                                   callback_group=self.group)
        self.get_logger().info("search ready")

    def _discover(self) -> None:
        """Offer the replicas now in the graph to the evaluation's sets (a lost one stays lost)."""
        sets = self._replica_sets
        if sets is not None:
            names = self.get_node_names()
            for kind, role in ROLE_OF_KIND.items():
                sets[role].offer(replicas_among(names, kind))

    def _replicas(self) -> dict[str, Replicas] | None:
        """The replica sets of an evaluation by role (None when the ``replicas`` parameter asks
        for none), once every kind has as many replicas as it asks for."""
        counts = replica_counts(self.get_parameter("replicas").value)
        if counts is None:
            return None
        sets = {role: Replicas(kind) for kind, role in ROLE_OF_KIND.items()}
        self._replica_sets = sets
        self._discover()
        wait = self.get_parameter("replica_wait").value
        deadline = time.monotonic() + wait
        for kind, role in ROLE_OF_KIND.items():
            count = counts[kind]
            if not sets[role].wait_for(count, max(0.0, deadline - time.monotonic())):
                self._replica_sets = None
                raise RuntimeError(f"{len(sets[role].live)} of {count} {kind} replicas joined "
                                   f"the domain in {wait:.0f} s")
        self.get_logger().info("replicas: " + ", ".join(
            name for s in sets.values() for name in s.live))
        return sets

    def on_goal(self, goal):
        # One evaluation at a time, counted from its acceptance: a second goal that came between
        # the first's acceptance and its start would otherwise be accepted too, and run after it.
        # Released when the accepted goal's execute ends.
        if not self._busy.acquire(blocking=False):
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def execute(self, goal_handle):
        goal = goal_handle.request
        result = Evaluate.Result()
        try:
            try:
                result = self._evaluate(goal_handle, goal, result)
            except Stopped:  # cancelled before any task finished
                goal_handle.canceled()
                result.success, result.message = False, "cancelled"
                return result
            except Exception as err:  # whatever a goal provokes ends it, never the node
                message = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
                if not isinstance(err, (RuntimeError, ValueError, KeyError, TimeoutError,
                                        OSError)):  # not a refusal of bad input: a bug
                    message = f"{type(err).__name__}: {message}"
                    self.get_logger().error(traceback.format_exc())
                self.get_logger().error(f"evaluation failed: {message}")
                goal_handle.abort()
                result.success, result.message = False, message
                return result
        finally:
            self.blocks.remove_all()  # those of batches a failed evaluation left under way
            self._busy.release()
        if result.success:
            goal_handle.succeed()
        else:  # cancelled after some tasks: their partial report is written
            goal_handle.canceled()
        return result

    def _evaluate(self, goal_handle, goal, result):
        config = SearchConfig(setup=goal.setup, fold=goal.fold,
                              tasks_per_template=goal.tasks_per_template, tasks=tuple(goal.tasks),
                              k=goal.k, actions=goal.actions or "cache", tau=goal.tau,
                              tau_prime=goal.tau_prime, batch=self.get_parameter("batch").value,
                              fwd=self.get_parameter("forward_model").value,
                              classifier=self.get_parameter("classifier").value,
                              gt_samples=self.get_parameter("gt_samples").value,
                              record_latents=self.get_parameter("record_latents").value,
                              predicted_frames=self.get_parameter("predicted_frames").value,
                              record_frames=self.get_parameter("record_frames").value,
                              context_resolution=self.get_parameter("context_resolution").value)
        sweep = sorted(set(goal.tau_primes))
        tau_primes = sweep or [goal.tau_prime]
        check_config(config, self.cache, tau_primes)  # everything, before any file is made
        out = checked_out_dir(goal.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / ".evaluating", "w") as lock:
            try:  # released by the kernel however this process ends
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RuntimeError(f"another evaluation is writing {out}") from None
            return self._evaluate_into(out, config, tau_primes, bool(sweep), goal_handle, result)

    def _evaluate_into(self, out, config, tau_primes, sweep, goal_handle, result):
        """Evaluate into ``out``, resuming the unfinished evaluation of the same config there."""
        dirs = {t: run_dir(out, t, sweep) for t in tau_primes}
        identity = {**asdict(config), "tau_primes": tau_primes}
        resumed = to_resume(out, dirs.values(), identity)
        resume = bool(resumed)
        pipeline = GraphPipeline(self, self._replicas())
        recorders = {}
        for tau_prime, directory in dirs.items():
            directory.mkdir(parents=True, exist_ok=True)
            for stale in ("report.json", PARTIAL_REPORT):  # an earlier run's
                (directory / stale).unlink(missing_ok=True)
            log = directory / "rollouts.mcap"
            if resume:
                recorders[tau_prime], kept = McapRecorder.resume(
                    log, lambda type_name, cdr: task_of(type_name, cdr) in resumed)
                self.get_logger().info(f"resuming {log}: {len(resumed)} tasks done, {kept} "
                                       f"messages kept")
            else:
                recorders[tau_prime] = McapRecorder(log)
            recorders[tau_prime].add_metadata("search_config", {"json": json.dumps(
                asdict(replace(config, tau_prime=tau_prime)))})
        progress_log = ProgressLog(out, identity, fresh=not resume)

        def task_done(task_id, scores):
            for recorder in recorders.values():  # the rollouts on disk before the task is marked
                recorder.flush()
            progress_log.task_done(task_id, scores)

        images = self.get_parameter("record_images").value

        def record(tau_prime, rollout):
            cdr = record_cdr(rollout, replace(config, tau_prime=tau_prime),
                             pipeline.classifier_name)
            record_rollout(recorders[tau_prime], rollout, cdr, images, self.live)

        def progress(done, total, task_id):
            if goal_handle.is_cancel_requested:
                raise Stopped()
            fb = Evaluate.Feedback(tasks_done=done, tasks_resumed=len(resumed), tasks_total=total,
                                   last_task=task_id,
                                   forward_model=self.get_parameter("forward_model").value)
            goal_handle.publish_feedback(fb)

        try:
            reports = run_sweep(config, self.cache, pipeline, tuple(tau_primes), record=record,
                                progress=progress, done=resumed, on_task=task_done)
        finally:
            self._replica_sets = None
            progress_log.close()
            for recorder in recorders.values():
                recorder.close()
        for report in reports.values():
            report["latent_batches_in_shared_memory"] = pipeline.batches_in_shared_memory
            report["requests_with_object_states"] = pipeline.requests_with_object_states
        last = reports[tau_primes[-1]]
        # A cancelled run's report is partial.json, not report.json: a report.json marks an
        # evaluation finished, and the same goal again then starts over instead of resuming.
        name = PARTIAL_REPORT if last.get("partial") else "report.json"
        for tau_prime, report in reports.items():
            report["mcap"] = str(dirs[tau_prime] / "rollouts.mcap")
            (dirs[tau_prime] / name).write_text(json.dumps(report, indent=1))
        if last.get("partial"):
            result.success = False
            result.message = f"cancelled after {last['num_tasks']} of {last['tasks_planned']} " \
                f"tasks (a partial report)"
        else:
            result.success, result.message = True, f"{last['num_tasks']} tasks"
        result.report_path = str(dirs[tau_primes[-1]] / name)
        result.mcap_path = last["mcap"]
        result.auccess, result.optimal_auccess = last["auccess"], last["optimal_auccess"]
        result.rand_auccess = last["rand_auccess"]
        return result

    def destroy_node(self):
        self.blocks.close()
        super().destroy_node()


def main(args=None):
    run_node(SearchNode, args)


if __name__ == "__main__":
    main()
