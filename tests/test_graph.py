"""The node graph with real processes, in a private ROS domain with localhost-only discovery.

One graph (sim, fwd, classifier, search) serves all tests of this module; each test cleans up what it
starts. Synchronisation is by service/action responses and feedback, never by sleeping.
"""
import collections
import json
import os
import signal
import sys
import threading

import numpy as np
import pytest

from phyre_bench.cache import build_cache
from phyre_bench.taskset import load_tasks
from phyre_ros.graph import DEFAULT_CONFIG, Graph
from phyre_ros.launch import MODULES, NodeSpec, load_graph_config
from ros_glue import convert
from ros_glue.services import CHECKPOINT_ROOTS
from search_node.search import SearchConfig, select_tasks

from .blocking import BLOCKER

pytestmark = pytest.mark.slow  # real node processes

K = 20


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from domain_coordinator import domain_id
    out = tmp_path_factory.mktemp("graph")
    ids = select_tasks(SearchConfig(tasks_per_template=1), list(load_tasks()))[:6]
    cache_path = out / "cache.npz"
    build_cache(ids, 100, workers=1, work_dir=out / "work", progress=False).save(cache_path)
    # The tests' own checkpoints live under pytest's temporary directory.
    roots = {"checkpoint_roots": os.pathsep.join((CHECKPOINT_ROOTS,
                                                  str(tmp_path_factory.getbasetemp())))}
    # record_frames "all": the end-to-end test replays the log through a frame classifier.
    specs = load_graph_config(DEFAULT_CONFIG, {"search": {"cache": str(cache_path), "batch": 8,
                                                          "record_frames": "all"},
                                               "sim": {"workers": 2}, "fwd": roots,
                                               "classifier": roots})
    with domain_id() as domain, Graph(out, specs, domain) as g:
        g.task_ids, g.cache_path, g.out = ids, cache_path, out
        yield g


def _goal(graph, out_dir):
    from phyre_msgs.action import Evaluate
    return Evaluate.Goal(setup="ball_within_template", fold=0, tasks=graph.task_ids,
                         k=K, tau=1, tau_prime=6, out_dir=str(out_dir))


def _call(graph, srv_type, name, request, timeout=60):
    from ros_glue.services import call, open_client
    client = open_client(graph.node, srv_type, name)
    try:
        return call(client, request, timeout)
    finally:
        graph.node.destroy_client(client)


def _records(path):
    from phyre_ros.offline import read_records
    return list(read_records(path))


def _valid_counts(graph, task_ids) -> list[int]:
    from phyre_bench.cache import ActionCache
    cache = ActionCache.load(graph.cache_path)
    return [int((cache.statuses_for(t)[:K] != 0).sum()) for t in task_ids]


def _expected_rollouts(graph, task_ids):
    return sum(_valid_counts(graph, task_ids))


def test_evaluation_end_to_end_records_every_rollout(graph, tmp_path):
    cpu_before = graph.launcher.cpu_seconds()
    result = graph.evaluate(_goal(graph, tmp_path / "run"), timeout=600)
    cpu_after = graph.launcher.cpu_seconds()
    # Every node's CPU time is read from /proc, and the simulator and forward model worked.
    assert set(cpu_after) == {s.name for s in graph.specs}
    assert all(cpu_after[n] >= cpu_before[n] for n in cpu_after)
    assert cpu_after["sim"] > cpu_before["sim"] and cpu_after["fwd"] > cpu_before["fwd"]
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert result.success and report["auccess"] <= report["optimal_auccess"] + 1e-12
    assert sorted(report["attempts"]) == sorted(graph.task_ids)
    records = _records(tmp_path / "run" / "rollouts.mcap")
    tasks = sorted(report["attempts"])
    assert len(records) == _expected_rollouts(graph, tasks)
    assert {r.model for r in records} == {"oracle"}
    # The oracle reads no object states: only the batches simulated before its first answer
    # (at most the 6 under way at once, one request each: every rollout's frames are made) carry
    # them.
    batches = sum(-(-int(n) // 8) for n in _valid_counts(graph, tasks))
    assert batches > 6 and report["requests_with_object_states"] <= 6
    # An independent reader decodes the file with the schemas it carries (no ROS types needed).
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(tmp_path / "run" / "rollouts.mcap", "rb") as f:
        decoded = [(c.topic, m.log_time, d) for _, c, m, d in
                   make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    rollouts = {(t, d.task_id): d for topic, t, d in decoded if topic == "/search/rollouts"}
    assert len(rollouts) == len(records) and next(iter(rollouts.values())).context.height == 256
    # Beside each rollout whose predicted frames are recorded (all, in this graph), a PNG that
    # decodes, outside ROS, to the record's own frames: context, then prediction, truth below it.
    _check_rollout_images(decoded, rollouts)
    # rosbags reads the directory as a rosbag2 bag (metadata.yaml + mcap), types from the file.
    from rosbags.highlevel import AnyReader
    with AnyReader([tmp_path / "run"]) as bag:
        msgs = [bag.deserialize(raw, c.msgtype) for c, _, raw in bag.messages()
                if c.topic == "/search/rollouts"]
    assert len(msgs) == len(records) and msgs[0].task_id == records[0].task_id
    assert "message_count: %d" % len(records) in (tmp_path / "run" / "metadata.yaml").read_text()
    # FPA of the oracle is exactly 100 %, and replay through a classifier node gives the same AUCCESS.
    from phyre_ros.offline import fpa_table
    table = fpa_table(tmp_path / "run" / "rollouts.mcap")
    assert table["mean"] == 100.0
    assert table["no_motion_mean"] < 100.0  # not predicting motion costs FPA: the reference is real
    from phyre_ros.cli import main
    assert main(["replay", str(tmp_path / "run" / "rollouts.mcap"), "--cache", str(graph.cache_path),
                 "--out", str(tmp_path / "replay")]) == 0
    replayed = json.loads((tmp_path / "replay" / "report.json").read_text())
    assert replayed["auccess"] == report["auccess"]
    assert replayed["attempts"] == report["attempts"]


def test_frames_passed_on_undecoded_score_as_in_process(graph, tmp_path):
    """With the default log (the FPA samples' predicted frames only) the search passes the
    simulator's context and the oracle's predicted frames on to the classifier in their own
    messages, decoding the predictions of no other batch (``GraphPipeline.passes_messages``), and
    logs each action's context in the simulator's bytes: the scores, attempts and logged
    contexts are those of an in-process run."""
    from phyre_bench.cache import ActionCache
    from search_node.pipeline import InProcessPipeline
    from search_node.search import run_search
    graph.set_parameter("search", "record_frames", "sampled")
    try:
        graph.evaluate(_goal(graph, tmp_path / "sampled"), timeout=600)
    finally:
        graph.set_parameter("search", "record_frames", "all")
    records = _records(tmp_path / "sampled" / "rollouts.mcap")
    with_frames = [r for r in records if r.predicted.count]
    assert 0 < len(with_frames) < len(records)
    config = SearchConfig(tasks=tuple(graph.task_ids), k=K, tau=1, tau_prime=6, batch=8)
    local = []
    report = run_search(config, ActionCache.load(graph.cache_path),
                        InProcessPipeline("oracle", "touch"), record=local.append,
                        task_ids=graph.task_ids)
    assert [(r.task_id, r.score) for r in records] == [(r.task_id, r.score) for r in local]
    # Each record's context is the simulator's Zstandard frame of that action, logged as it came
    # (convert.row_msgs): it decodes to the in-process rollout's context.
    for record, rollout in zip(records, local):
        assert np.array_equal(_frames_of(record.context), rollout.context)
    assert json.loads((tmp_path / "sampled" / "report.json").read_text())["attempts"] == \
        report["attempts"]
    assert len({r.score for r in records}) > 1


def _frames_of(msg) -> np.ndarray:
    """A decoded phyre_msgs/Frames, by hand: zstd-compressed (or raw) uint8 codes."""
    import zstandard
    data = bytes(msg.data)
    if msg.encoding == "zstd":
        data = zstandard.ZstdDecompressor().decompress(data)
    return np.frombuffer(data, np.uint8).reshape(msg.count, msg.height, msg.width)


def _check_rollout_images(decoded, rollouts) -> None:
    import io

    from PIL import Image

    from phyre_bench.render import PANEL, panel_origin, upsample
    images = [(t, d) for topic, t, d in decoded if topic == "/search/rollout_image"]
    infos = [d.data for topic, _, d in decoded if topic == "/search/rollout_info"]
    assert len(images) == len(infos) == len(rollouts)
    for log_time, image in images:
        record = rollouts[(log_time, image.header.frame_id)]
        assert image.format == "png"
        codes = np.array(Image.open(io.BytesIO(bytes(image.data))))  # palette indices = codes
        context, predicted = _frames_of(record.context), _frames_of(record.predicted)
        truth = _frames_of(record.gt_frames) if record.gt_frames.count else None
        rows = [(0, c, f) for c, f in enumerate(upsample(context))]
        rows += [(0, len(context) + c, f) for c, f in enumerate(upsample(predicted))]
        if truth is not None:
            rows += [(1, len(context) + c, f) for c, f in enumerate(upsample(truth))]
        assert codes.shape[0] == (2 if truth is not None else 1) * (PANEL + 4) - 4
        for row, column, frame in rows:
            top, left = panel_origin(row, column)
            np.testing.assert_array_equal(codes[top:top + PANEL, left:left + PANEL], frame[::-1])
    assert sorted(text.split()[0] for text in infos) == sorted(task for _, task in rollouts)


def test_services_refuse_malformed_requests_and_keep_serving(graph):
    from phyre_msgs.msg import Frames
    from phyre_msgs.srv import Rollout, Score, Simulate
    task = graph.task_ids[0]
    bad = [
        Simulate.Request(task_id="99999:000", actions=[0.5, 0.5, 0.5]),
        Simulate.Request(task_id=task, actions=[]),
        Simulate.Request(task_id=task, actions=[0.5, float("nan"), 0.5]),
        Simulate.Request(task_id=task, actions=[0.5, 1.5, 0.5]),
        Simulate.Request(task_id=task, actions=[0.5, 0.5]),
        Simulate.Request(task_id=task, actions=[0.5, 0.5, 0.5] * 1001),
        Simulate.Request(task_id=task, actions=[0.5, 0.5, 0.5], frames=99),
    ]
    for req in bad:
        res = _call(graph, Simulate, "/sim/simulate", req)
        assert not res.success and res.message
    good = _call(graph, Simulate, "/sim/simulate",
                 Simulate.Request(task_id=task, actions=[0.5, 0.9, 0.3], frames=2))
    assert good.success and good.frames.count == 2 and len(good.statuses) == 1
    res = _call(graph, Rollout, "/fwd/rollout", Rollout.Request(
        task_id=task, actions=[0.5, 0.9, 0.3], context=Frames(count=1, height=256, width=256,
                                                             data=bytes(100)), tau_prime=2))
    assert not res.success and "bytes" in res.message
    # A header whose sizes overflow (found by fuzzing: it used to end the node) is answered too.
    huge = 2 ** 32 - 1
    res = _call(graph, Rollout, "/fwd/rollout", Rollout.Request(
        task_id=task, actions=[0.5, 0.9, 0.3], context=Frames(count=huge, height=huge, width=huge,
                                                             encoding="zstd", data=bytes(8)),
        tau_prime=2))
    assert not res.success and res.message
    frames = convert.frames_to_msg(np.zeros((1, 1, 256, 256), np.uint8))
    res = _call(graph, Rollout, "/fwd/rollout", Rollout.Request(
        task_id=task, actions=[0.5, 0.9, 0.3], context=frames, tau_prime=2))
    assert res.success  # and the node still serves
    res = _call(graph, Score, "/classifier/score", Score.Request(rollouts=0))
    assert not res.success and "empty" in res.message
    res = _call(graph, Score, "/classifier/score", Score.Request(
        rollouts=1, frames=Frames(count=2, height=4, width=4, data=bytes(32))))
    assert not res.success and "256-px" in res.message  # touch's reach is in 256-px pixels
    two = Frames(count=2, height=256, width=256, data=bytes(2 * 256 * 256))
    res = _call(graph, Score, "/classifier/score", Score.Request(rollouts=1, frames=two))
    assert res.success and len(res.scores) == 1
    res = _call(graph, Score, "/classifier/score", Score.Request(rollouts=1, frames=two,
                                                                 prefixes=[1, 2]))
    assert res.success and len(res.scores) == 2  # one score per prefix
    res = _call(graph, Score, "/classifier/score", Score.Request(rollouts=1, frames=two,
                                                                 prefixes=[3]))
    assert not res.success and "prefixes" in res.message


def _evaluate_swapping_after_task_1(graph, goal, second: str):
    """Evaluate ``goal`` with the search's forward model switched from fwd to node ``second`` at
    task 1's feedback → the result. The first model holds the batches it has until the swap has
    landed, so later batches are left for the second however fast the search runs on (a swap that
    landed after the last batch once failed the live-swap test)."""
    graph.set_parameter("search", "forward_model", "fwd")  # discovery now, not mid-run
    swapped = threading.Event()
    first = graph.launcher.procs["fwd"].pid

    def swap():
        try:
            graph.set_parameter("search", "forward_model", second)
        finally:
            os.kill(first, signal.SIGCONT)

    def on_feedback(fb):
        if fb.tasks_done == 1 and not swapped.is_set():
            os.kill(first, signal.SIGSTOP)
            swapped.set()
            threading.Thread(target=swap).start()

    from ros_glue.services import wait_for
    try:
        handle = graph.send_goal(goal, on_feedback)
        result = wait_for(handle.get_result_async(), 600).result
    finally:
        os.kill(first, signal.SIGCONT)
        graph.set_parameter("search", "forward_model", "fwd")
        graph.launcher.stop(second)
    assert swapped.is_set()
    return result


def _check_one_switch(graph, out_dir, first: str, second: str) -> None:
    """Every rollout is in the log once, and the log's model changes once, between batches."""
    report = json.loads((out_dir / "report.json").read_text())
    records = _records(out_dir / "rollouts.mcap")
    keys = [(r.task_id, tuple(np.round(r.action, 6))) for r in records]
    assert len(keys) == len(set(keys)) == _expected_rollouts(graph, sorted(report["attempts"]))
    models = [r.model for r in records]
    assert models[0] == first and models[-1] == second
    switches = sum(1 for a, b in zip(models, models[1:]) if a != b)
    assert switches == 1


def test_live_swap_of_forward_model_loses_and_duplicates_nothing(graph, tmp_path):
    graph.add_node(NodeSpec("fwd_b", "fwd", {"model": "static"}))
    result = _evaluate_swapping_after_task_1(graph, _goal(graph, tmp_path / "swap"), "fwd_b")
    assert result.success, result.message
    _check_one_switch(graph, tmp_path / "swap", "oracle", "static")


def test_an_object_model_swapped_in_mid_run_gets_the_object_states(graph, tmp_path):
    """The oracle reads no object states, so the batches after its first answer are simulated
    without them; IN, swapped in mid-run, refuses such a batch, and the search gets the batch's
    states simulated, sends it again and sends states with the batches after it."""
    from phyre_msgs.action import Evaluate
    graph.add_node(NodeSpec("fwd_in", "fwd", {"model": "in",
                                              "checkpoint": "checkpoints/in_within_f0.pt"}))
    goal = Evaluate.Goal(setup="ball_within_template", fold=0, tasks=graph.task_ids, k=K, tau=3,
                         tau_prime=3, out_dir=str(tmp_path / "to_in"))
    result = _evaluate_swapping_after_task_1(graph, goal, "fwd_in")
    assert result.success, result.message
    _check_one_switch(graph, tmp_path / "to_in", "oracle", "in")


def test_launcher_restarts_a_crashed_node(graph):
    from phyre_msgs.srv import Score
    old = graph.launcher.procs["classifier"]
    old.send_signal(signal.SIGKILL)
    old.wait(30)
    restarted = threading.Event()
    for _ in range(200):  # the launcher's watchdog checks twice a second
        if graph.launcher.procs["classifier"].pid != old.pid:
            restarted.set()
            break
        restarted.wait(0.1)
    assert restarted.is_set()
    # The old endpoint may linger in discovery: the call retries until the new node answers.
    res = _call(graph, Score, "/classifier/score", Score.Request(rollouts=0))
    assert not res.success and "empty" in res.message
    assert graph.launcher.restarts["classifier"] == 1
    assert graph.launcher.procs["classifier"].pid != old.pid


def test_load_swaps_the_model_in_place(graph):
    from phyre_bench.batch import simulate_many
    from phyre_msgs.srv import Load, Rollout
    task = graph.task_ids[0]
    actions = np.array([[0.5, 0.9, 0.3]], np.float32)
    _, frames, _ = simulate_many(task, actions, 2)
    request = Rollout.Request(task_id=task, actions=actions.ravel().tolist(),
                              context=convert.frames_to_msg(frames[:, :1]), tau_prime=1)
    try:
        assert not _call(graph, Load, "/fwd/load", Load.Request(spec="nonsense")).success
        assert _call(graph, Load, "/fwd/load", Load.Request(spec="static")).success
        res = _call(graph, Rollout, "/fwd/rollout", request)
        assert res.success and res.model == "static"
        np.testing.assert_array_equal(convert.frames_from_msg(res.predicted)[0], frames[0, 0])
    finally:
        assert _call(graph, Load, "/fwd/load", Load.Request(spec="oracle")).success
    res = _call(graph, Rollout, "/fwd/rollout", request)
    assert res.model == "oracle"
    np.testing.assert_array_equal(convert.frames_from_msg(res.predicted)[0], frames[0, 1])


def test_play_publishes_viewer_images(graph):
    from sensor_msgs.msg import Image

    from phyre_msgs.srv import Simulate
    got = []
    done = threading.Event()

    def on_image(msg):
        got.append(msg)
        done.set()

    sub = graph.node.create_subscription(Image, "/sim/image", on_image, 20)
    try:
        res = _call(graph, Simulate, "/sim/play",
                    Simulate.Request(task_id=graph.task_ids[0], actions=[0.5, 0.9, 0.3]))
        assert res.success
        assert done.wait(30)
    finally:
        graph.node.destroy_subscription(sub)
    image = got[0]
    assert (image.encoding, image.height, image.width, image.step) == ("rgb8", 256, 256, 768)
    assert len(image.data) == 256 * 256 * 3


def test_an_evaluation_can_be_cancelled(graph, tmp_path):
    from action_msgs.msg import GoalStatus

    from ros_glue.services import wait_for
    first = threading.Event()
    handle = graph.send_goal(_goal(graph, tmp_path / "cancel"), lambda fb: first.set())
    assert first.wait(120)
    wait_for(handle.cancel_goal_async(), 30)
    outcome = wait_for(handle.get_result_async(), 120)
    assert outcome.status == GoalStatus.STATUS_CANCELED
    assert outcome.result.message.startswith("cancelled")
    # The tasks finished before the cancel have a partial report, which no resume mistakes for
    # a finished evaluation's report.json.
    if outcome.result.report_path:
        partial = json.loads(open(outcome.result.report_path).read())
        assert outcome.result.report_path.endswith("partial.json") and partial["partial"]
        assert 0 < partial["num_tasks"] < partial["tasks_planned"] == len(graph.task_ids)
        assert not (tmp_path / "cancel" / "report.json").exists()


def test_learned_checkpoints_serve_the_graph_like_in_process(graph, tmp_path, joint_checkpoint):
    """A τ′ sweep of a learned model (one rollout per action, scored on its prefixes, latents
    included) through the graph gives, at every τ′, what an in-process run of that τ′ alone gives."""
    from phyre_bench.cache import ActionCache
    from search_node.pipeline import InProcessPipeline
    from search_node.search import run_search
    roots = os.pathsep.join((CHECKPOINT_ROOTS, str(joint_checkpoint.parent)))
    graph.add_node(NodeSpec("fwd_joint", "fwd", {"model": "dec_joint", "tau": 1,
                                                 "checkpoint": str(joint_checkpoint),
                                                 "checkpoint_roots": roots}))
    graph.add_node(NodeSpec("cls_joint", "classifier", {"classifier": "conv3d_latent",
                                                        "checkpoint": str(joint_checkpoint),
                                                        "checkpoint_roots": roots}))
    from phyre_msgs.action import Evaluate
    tasks = graph.task_ids[:2]
    goal = Evaluate.Goal(setup="ball_within_template", fold=0, tasks=tasks, k=K, tau=1,
                         tau_prime=4, tau_primes=[1, 4], out_dir=str(tmp_path / "learned"))
    try:
        graph.set_parameter("search", "forward_model", "fwd_joint")
        graph.set_parameter("search", "classifier", "cls_joint")
        # Context drawn at the models' 32 px, as the launcher would pick; in-process below: 256.
        graph.set_parameter("search", "context_resolution", 32)
        result = graph.evaluate(goal, timeout=600)
    finally:
        graph.set_parameter("search", "forward_model", "fwd")
        graph.set_parameter("search", "classifier", "classifier")
        graph.set_parameter("search", "context_resolution", 256)
        graph.launcher.stop("fwd_joint")
        graph.launcher.stop("cls_joint")
    assert result.report_path == str(tmp_path / "learned" / "tau_prime_4" / "report.json")
    pipeline = InProcessPipeline(f"dec_joint:{joint_checkpoint}", f"conv3d_latent:{joint_checkpoint}")
    scores = {}
    for tau_prime in (1, 4):
        records = _records(tmp_path / "learned" / f"tau_prime_{tau_prime}" / "rollouts.mcap")
        assert {r.model for r in records} == {"dec_joint"} and {r.classifier for r in records} == {
            "conv3d_latent"}
        assert {r.tau_prime for r in records} == {tau_prime}
        report = json.loads((tmp_path / "learned" / f"tau_prime_{tau_prime}" / "report.json")
                            .read_text())
        config = SearchConfig(tasks=tuple(tasks), k=K, tau=1, tau_prime=tau_prime, batch=8)
        local = run_search(config, ActionCache.load(graph.cache_path), pipeline, task_ids=tasks)
        assert report["auccess"] == pytest.approx(local["auccess"], abs=1e-12)
        assert report["attempts"] == local["attempts"]
        scores[tau_prime] = {(r.task_id, tuple(np.round(r.action, 6))): r.score for r in records}
        assert len(scores[tau_prime]) == len(records) and len(set(scores[tau_prime].values())) > 1
    assert result.auccess == pytest.approx(report["auccess"], abs=1e-12)
    assert scores[1] != scores[4]  # each τ′ is scored on its own prefix
    # Every batch's latents went in shared memory (one host), and no block outlived its batch.
    per_task = collections.Counter(r.task_id for r in records)
    assert report["latent_batches_in_shared_memory"] == sum(-(-n // 8) for n in per_task.values())
    from ros_glue.latent_blocks import PROBE, SHM
    assert [p.name for p in SHM.glob("phyre_ros_latents_*")
            if not p.name.endswith(PROBE)] == []
    assert {convert.frames_from_msg(r.context).shape[-1] for r in records} == {32}
    from phyre_ros.offline import fpa_table  # compares the 32-px predictions with 256-px truth
    assert fpa_table(tmp_path / "learned" / "tau_prime_4" / "rollouts.mcap")["rollouts"] == 2 * 4


def _set_parameters(graph, node, **values):
    """One set_parameters request with every given string parameter → the results."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    request = SetParameters.Request(parameters=[
        Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                  string_value=value))
        for name, value in values.items()])
    return _call(graph, SetParameters, f"/{node}/set_parameters", request).results


def _parameters(graph, node, *names):
    from rcl_interfaces.srv import GetParameters
    res = _call(graph, GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=names))
    return tuple(v.string_value for v in res.values)


def _rollout_model(graph):
    """The model that serves the fwd node's next rollout (3 context frames: the shipped Dec's)."""
    from phyre_bench.batch import simulate_many
    from phyre_msgs.srv import Rollout
    task = graph.task_ids[0]
    actions = np.array([[0.5, 0.9, 0.3]], np.float32)
    _, frames, _ = simulate_many(task, actions, 3)
    res = _call(graph, Rollout, "/fwd/rollout", Rollout.Request(
        task_id=task, actions=actions.ravel().tolist(),
        context=convert.frames_to_msg(frames[:, :3]), tau_prime=1))
    assert res.success, res.message
    return res.model


def test_a_refused_parameter_set_says_why_and_keeps_the_old_model(graph, tmp_path, capsys):
    from phyre_ros.cli import main
    garbage = tmp_path / "garbage.pt"
    garbage.write_text("not a checkpoint")
    [alone] = _set_parameters(graph, "fwd", model="dec")
    assert not alone.successful and "needs a checkpoint" in alone.reason
    pair = _set_parameters(graph, "fwd", model="dec", checkpoint=str(garbage))
    assert [r.successful for r in pair] == [False, False]
    assert "not a phyre-ros checkpoint" in pair[0].reason
    [unknown] = _set_parameters(graph, "classifier", classifier="nonsense")
    assert not unknown.successful and "unknown classifier" in unknown.reason
    assert _parameters(graph, "fwd", "model", "checkpoint") == ("oracle", "")
    assert _parameters(graph, "classifier", "classifier") == ("touch",)
    assert _rollout_model(graph) == "oracle"
    # The same refusals from the command line: exit 2, one line with the node's reason.
    capsys.readouterr()
    for args, reason in ((["--fwd", "nonsense"], "unknown forward model"),
                         (["--fwd", f"dec:{garbage}"], "not a phyre-ros checkpoint"),
                         (["--classifier", "touch:checkpoints/x.pt"], "takes no checkpoint")):
        assert main(["swap", str(graph.domain_id), *args]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and reason in lines[0] and "old model" in lines[0]
    assert _parameters(graph, "fwd", "model", "checkpoint") == ("oracle", "")
    assert _rollout_model(graph) == "oracle"


def test_model_and_checkpoint_set_in_one_call_load_together(graph):
    from phyre_msgs.srv import Load
    from phyre_ros.graph import DEFAULT_CONFIG
    checkpoint = str(DEFAULT_CONFIG.parent.parent / "checkpoints" / "dec_within_f0.pt")
    try:
        # dec alone needs a checkpoint: set one by one, the first would be refused.
        assert all(r.successful for r in _set_parameters(graph, "fwd", model="dec",
                                                         checkpoint=checkpoint))
        assert _parameters(graph, "fwd", "model", "checkpoint") == ("dec", checkpoint)
        assert _rollout_model(graph) == "dec"
        # ~/load sets the parameters to what it loaded.
        assert _call(graph, Load, "/fwd/load", Load.Request(spec="static")).success
        assert _parameters(graph, "fwd", "model", "checkpoint") == ("static", "")
        assert _rollout_model(graph) == "static"
    finally:
        assert all(r.successful for r in _set_parameters(graph, "fwd", model="oracle",
                                                         checkpoint=""))
    assert _rollout_model(graph) == "oracle"


class _WithoutSimulator(NodeSpec):
    """A node started in a process where the simulator and the task set cannot be imported."""

    def command(self) -> list[str]:
        module, args = MODULES[self.kind], super().command()[3:]  # after `python -m MODULE`
        return [sys.executable, "-c", BLOCKER + f"import runpy\nsys.argv = [{module!r}] + {args!r}\n"
                f"runpy.run_module({module!r}, run_name='__main__')"]


def test_object_models_serve_the_graph_from_messages_alone(graph, tmp_path):
    """IN and Tx nodes that cannot import the simulator or the task set serve a real evaluation
    from the frames and object states of the messages, exactly as in-process."""
    from phyre_bench.cache import ActionCache
    from phyre_msgs.action import Evaluate
    from search_node.pipeline import InProcessPipeline
    from search_node.search import run_search
    tasks = graph.task_ids[:2]
    for name in ("in", "tx"):
        checkpoint = f"checkpoints/{name}_within_f0.pt"
        graph.add_node(_WithoutSimulator(f"fwd_{name}", "fwd", {"model": name,
                                                                "checkpoint": checkpoint}))
        goal = Evaluate.Goal(setup="ball_within_template", fold=0, tasks=tasks, k=K, tau=3,
                             tau_prime=3, out_dir=str(tmp_path / name))
        try:
            graph.set_parameter("search", "forward_model", f"fwd_{name}")
            result = graph.evaluate(goal, timeout=600)
        finally:
            graph.set_parameter("search", "forward_model", "fwd")
            graph.launcher.stop(f"fwd_{name}")
        assert result.success, result.message
        assert {r.model for r in _records(tmp_path / name / "rollouts.mcap")} == {name}
        config = SearchConfig(tasks=tuple(tasks), k=K, tau=3, tau_prime=3, batch=8)
        local = run_search(config, ActionCache.load(graph.cache_path),
                           InProcessPipeline(f"{name}:{checkpoint}", "touch"), task_ids=tasks)
        report = json.loads((tmp_path / name / "report.json").read_text())
        assert report["attempts"] == local["attempts"]


def test_sampled_actions_through_the_graph_get_the_simulators_statuses(graph, tmp_path):
    """``uniform:42`` draws the action cache's own actions: through the graph, with statuses from
    the simulator node, the attempts must be the cached run's; another seed ranks other actions."""
    from phyre_msgs.action import Evaluate
    results = {}
    for actions in ("cache", "uniform:42", "uniform:9"):
        goal = Evaluate.Goal(setup="ball_within_template", fold=0, tasks=graph.task_ids[:3], k=K,
                             actions=actions, tau=1, tau_prime=2,
                             out_dir=str(tmp_path / actions.replace(":", "_")))
        result = graph.evaluate(goal, timeout=600)
        assert result.success, result.message
        results[actions] = json.loads(open(result.report_path).read())
    assert results["uniform:42"]["attempts"] == results["cache"]["attempts"]
    assert results["uniform:42"]["config"]["actions"] == "uniform:42"
    records = _records(tmp_path / "uniform_9" / "rollouts.mcap")
    cached = {tuple(r.action) for r in _records(tmp_path / "cache" / "rollouts.mcap")}
    assert records and not cached & {tuple(r.action) for r in records}


def test_load_is_confined_to_the_checkpoint_roots(graph, tmp_path):
    """~/load refuses any path outside the node's checkpoint roots before looking at it, so the
    answer is the same whether the file exists; a symlink out of a root is refused too; the old
    model goes on serving, and the roots cannot be widened from outside."""
    from phyre_msgs.srv import Load
    link = tmp_path / "escape.pt"
    link.symlink_to("/etc/passwd")
    answers = {}
    for path in ("/etc/passwd", "/etc/no-such-file", "/dev/zero", str(link)):
        res = _call(graph, Load, "/fwd/load", Load.Request(spec=f"dec:{path}"))
        assert not res.success and "outside this node's checkpoint_roots" in res.message
        answers[path] = res.message.replace(path, "PATH")
    assert answers["/etc/passwd"] == answers["/etc/no-such-file"]
    [widen] = _set_parameters(graph, "fwd", checkpoint_roots="/")
    assert not widen.successful
    assert _rollout_model(graph) == "oracle"
