"""The simulator streams what it simulates: which calls it picks, that the streamed object states
come from the same run, and, through a real graph in its own ROS domain, that a subscriber gets
consistent frames, object states and images during an evaluation. Waits are on received messages
with a bounded timeout, never sleeps."""
import threading

import numpy as np
import pytest

from phyre_bench.batch import simulate_many
from phyre_bench.render import to_rgb
from phyre_bench.taskset import load_tasks
from phyre_sim_node.streaming import StreamPicker
from ros_glue.convert import images_to_msgs


def test_picker_streams_the_first_call_with_frames_of_every_nth_task():
    picker = StreamPicker()
    calls = [("a", True), ("a", True), ("b", True), ("c", False), ("c", True), ("d", True),
             ("e", True)]
    picked = [task for task, has_frames in calls if picker.claim(task, 2, has_frames)]
    # Tasks a, c, e are the 1st, 3rd and 5th; c's first call has no frames, so its second streams.
    assert picked == ["a", "c", "e"]


def test_picker_takes_interleaved_calls_at_a_task_boundary_for_one_task():
    picker = StreamPicker()
    picked = [task for task in ["a", "b", "a", "b", "c"] if picker.claim(task, 1, True)]
    assert picked == ["a", "b", "c"]


def test_picker_streams_nothing_at_zero_and_retries_a_given_back_turn():
    off = StreamPicker()
    assert not any(off.claim(task, 0, True) for task in ["a", "b", "c"])
    picker = StreamPicker()
    assert picker.claim("a", 1, True)
    picker.give_back("a")  # its first action was invalid
    assert picker.claim("a", 1, True) and not picker.claim("a", 1, True)


def test_states_of_one_run_are_recorded_without_changing_the_batch():
    task_id = sorted(load_tasks())[0]
    actions = np.array([[0.5, 0.9, 0.3], [0.2, 0.8, 0.2], [0.7, 0.7, 0.4]], np.float32)
    plain = simulate_many(task_id, actions, 3, frames_only=True, resolution=64)
    statuses, frames, features = simulate_many(task_id, actions, 3, frames_only=True,
                                               resolution=64, features_of=(0,))
    _, _, all_features = simulate_many(task_id, actions[:1], 3, need_features=True,
                                       frames_only=True, resolution=64)
    np.testing.assert_array_equal(statuses, plain[0])
    np.testing.assert_array_equal(frames, plain[1])
    assert plain[2] is None and features[1] is None and features[2] is None
    np.testing.assert_array_equal(features[0], all_features[0])
    assert features[0].shape[1:] == (len(load_tasks()[task_id].objects) + 1, 14)


def test_images_are_the_frames_in_rgb_row_0_on_top():
    frames = np.zeros((2, 4, 8), np.uint8)
    frames[1, 0, :] = 6  # the floor row of the second frame, black
    images = images_to_msgs(frames, _stamp())
    assert [(i.height, i.width, i.step, i.encoding) for i in images] == [(4, 8, 24, "rgb8")] * 2
    rgb = np.frombuffer(bytes(images[1].data), np.uint8).reshape(4, 8, 3)
    np.testing.assert_array_equal(rgb, to_rgb(frames[1]))
    assert (rgb[-1] == 0).all() and (rgb[0] == 255).all()  # the floor is drawn at the bottom


def _stamp():
    from builtin_interfaces.msg import Time
    return Time(sec=1)


K = 20


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from domain_coordinator import domain_id

    from phyre_bench.cache import build_cache
    from phyre_ros.graph import DEFAULT_CONFIG, Graph
    from phyre_ros.launch import load_graph_config
    from search_node.search import SearchConfig, select_tasks
    out = tmp_path_factory.mktemp("stream")
    ids = select_tasks(SearchConfig(tasks_per_template=1), list(load_tasks()))[:3]
    cache_path = out / "cache.npz"
    build_cache(ids, K, workers=1, work_dir=out / "work", progress=False).save(cache_path)
    # The default graph (the sim in its own process, streaming every task), a small batch.
    specs = load_graph_config(DEFAULT_CONFIG, {"search": {"cache": str(cache_path), "batch": 8}})
    with domain_id() as domain, Graph(out, specs, domain) as g:
        g.task_ids = ids
        yield g


@pytest.mark.slow  # real node processes
def test_an_evaluation_streams_consistent_frames_objects_and_images(graph, tmp_path):
    from sensor_msgs.msg import Image

    from phyre_msgs.action import Evaluate
    from phyre_msgs.msg import Frames, ObjectStates
    from phyre_ros.offline import read_records
    from ros_glue import convert
    received = {"frames": [], "objects": [], "image": []}
    got_each = {name: threading.Event() for name in received}

    def keep(name):
        def on_message(msg):
            received[name].append(msg)
            got_each[name].set()
        return on_message

    subs = [graph.node.create_subscription(t, f"/sim/{name}", keep(name), 50)
            for name, t in (("frames", Frames), ("objects", ObjectStates), ("image", Image))]
    try:
        goal = Evaluate.Goal(setup="ball_within_template", fold=0, tasks=graph.task_ids, k=K,
                             tau=2, tau_prime=3, out_dir=str(tmp_path / "run"))
        assert graph.evaluate(goal, timeout=300).success
        # Published after the responses, from a callback of their own: they may still be on the way.
        assert all(event.wait(30) for event in got_each.values()), \
            {name: len(msgs) for name, msgs in received.items()}
    finally:
        for sub in subs:
            graph.node.destroy_subscription(sub)
    streamed = [convert.frames_from_msg(m) for m in received["frames"]]
    assert 1 <= len(streamed) <= len(graph.task_ids)  # one rollout per task, at most
    # What was streamed is what the search got: the context frames (τ = 2, 256 px) of a rollout
    # it recorded, colour codes 0-6.
    contexts = {convert.frames_from_msg(r.context).tobytes() for r in read_records(
        tmp_path / "run" / "rollouts.mcap")}
    for frames in streamed:
        assert frames.shape == (2, 256, 256) and frames.max() <= 6
        assert frames.tobytes() in contexts
    for msg in received["objects"]:
        states = convert.states_from_msg(msg)  # checks count × objects × 14 against the data
        assert 1 <= states.shape[0] <= 2 and states.shape[2] == 14
        np.testing.assert_array_equal(states[..., 4:8].sum(-1), 1)  # one shape per object
        np.testing.assert_array_equal(states[..., 8:14].sum(-1), 1)  # one colour per object
        assert (states[:, -1, 8] == 1).all()  # the red action ball comes last
    first = received["image"][0]
    assert (first.encoding, first.height, first.width, first.step) == ("rgb8", 256, 256, 768)
    rgb = np.frombuffer(bytes(first.data), np.uint8).reshape(256, 256, 3)
    assert any((rgb == to_rgb(frame)).all() for frames in streamed for frame in frames)
