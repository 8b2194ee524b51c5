"""The phyre_msgs interfaces (built by `make setup`) and the one numpy ↔ message conversion."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from ros_glue import convert


def test_simulate_service_round_trip_with_frames():
    from phyre_msgs.srv import Simulate
    req = Simulate.Request(task_id="00003:012", actions=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], frames=3)
    back = deserialize_message(serialize_message(req), Simulate.Request)
    assert back.task_id == "00003:012" and np.allclose(back.actions, req.actions)
    frames = np.random.RandomState(0).randint(0, 7, (2, 3, 256, 256)).astype(np.uint8)
    res = Simulate.Response(success=True, statuses=[1, -1], frames=convert.frames_to_msg(frames))
    back = deserialize_message(serialize_message(res), Simulate.Response)
    assert np.array_equal(convert.frames_from_msg(back.frames, (2, 3)), frames)
    assert list(back.statuses) == [1, -1]


def test_states_and_latents_round_trip():
    states = np.random.RandomState(1).rand(4, 3, 14).astype(np.float32)
    assert np.array_equal(convert.states_from_msg(convert.states_to_msg(states)), states)
    lat = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    assert np.array_equal(convert.latents_from_msg(*convert.latents_to_msg(lat)), lat)
    assert convert.latents_from_msg(*convert.latents_to_msg(None)) is None


@pytest.mark.parametrize("values,fragment", [
    ([], "empty"), ([0.1, 0.2], "K×3"), ([0.1, float("nan"), 0.2], "NaN"), ([0.1, 1.5, 0.2], "[0, 1]"),
])
def test_bad_actions_are_refused(values, fragment):
    with pytest.raises(ValueError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        convert.actions_from_msg(values)


def test_malformed_frames_are_refused():
    from phyre_msgs.msg import Frames
    with pytest.raises(ValueError):
        convert.frames_from_msg(Frames(count=2, height=4, width=4, data=bytes(20)))


@pytest.mark.parametrize("encoding", ["zstd", "raw"])
def test_frames_round_trip_in_each_encoding(encoding):
    frames = np.zeros((5, 2, 256, 256), np.uint8)
    frames[:, :, 100:140, 30:90] = 2  # a green block on white, like a scene
    frames[:, :, :5] = 6
    msg = convert.frames_to_msg(frames, encoding)
    back = deserialize_message(serialize_message(msg), type(msg))
    assert np.array_equal(convert.frames_from_msg(back, (5, 2)), frames)
    if encoding == "zstd":  # the point of the encoding: scenes travel in a tiny fraction
        assert len(back.data) < frames.nbytes / 100


@pytest.mark.parametrize("kwargs,fragment", [
    (dict(encoding="png", data=bytes(32)), "unknown frame encoding"),
    (dict(encoding="zstd", data=b"not zstd at all"), "not valid zstd"),
    (dict(encoding="", data=bytes(31)), "expected"),
])
def test_frames_with_bad_encodings_are_refused(kwargs, fragment):
    from phyre_msgs.msg import Frames
    with pytest.raises(ValueError, match=fragment):
        convert.frames_from_msg(Frames(count=2, height=4, width=4, **kwargs))


def test_zstd_frames_that_decompress_to_the_wrong_size_are_refused():
    from phyre_msgs.msg import Frames
    wrong = convert.frames_to_msg(np.zeros((3, 4, 4), np.uint8))
    with pytest.raises(ValueError):
        convert.frames_from_msg(Frames(count=2, height=4, width=4, encoding="zstd", data=wrong.data))


def test_rows_compressed_one_by_one_read_as_one_stream_and_split_undecoded():
    """The simulator's frames: one Zstandard frame per action. ``frames_from_msg`` reads them as
    one batch, and ``row_msgs`` gives each action's frames as a message of its own, the same
    bytes, which decodes to that action's frames; sizes that do not add up are refused."""
    rng = np.random.default_rng(3)
    frames = rng.integers(0, 7, (5, 3, 16, 16), dtype=np.uint8)
    msg, row_bytes = convert.rows_to_msg(frames)
    assert len(row_bytes) == 5 and sum(row_bytes) == len(msg.data)
    assert np.array_equal(convert.frames_from_msg(msg, (5, 3)), frames)
    rows = convert.row_msgs(msg, row_bytes)
    assert b"".join(bytes(row.data) for row in rows) == bytes(msg.data)
    for row, expected in zip(rows, frames):
        assert np.array_equal(convert.frames_from_msg(row), expected)
    batch = np.zeros((5, 4, 16, 16), np.uint8)
    convert.frames_into(msg, batch[:, 1:])
    assert np.array_equal(batch[:, 1:], frames)
    for wrong in (row_bytes[:-1], [row_bytes[0] + 1] + row_bytes[1:], row_bytes[:2]):
        with pytest.raises(ValueError, match="do not split"):
            convert.row_msgs(msg, wrong)
    with pytest.raises(ValueError, match="do not split"):
        convert.row_msgs(convert.frames_to_msg(frames, "raw"), row_bytes)


@pytest.mark.parametrize("encoding", ["zstd", "raw"])
def test_frames_decoded_into_columns_of_a_larger_array(encoding):
    """``frames_into`` fills a slice of a batch array straight from the message, and refuses a
    message whose frames do not fill it, bad zstd data, and data longer or shorter than claimed."""
    from phyre_msgs.msg import Frames
    rng = np.random.default_rng(2)
    frames = rng.integers(0, 7, (4, 3, 8, 8), dtype=np.uint8)
    batch = np.full((4, 5, 8, 8), 99, np.uint8)
    assert convert.frames_into(convert.frames_to_msg(frames, encoding), batch[:, 1:4]) is not None
    assert np.array_equal(batch[:, 1:4], frames) and (batch[:, [0, 4]] == 99).all()
    with pytest.raises(ValueError, match="do not fill"):
        convert.frames_into(convert.frames_to_msg(frames, encoding), batch[:, :2])
    longer = convert.frames_to_msg(np.zeros((13, 8, 8), np.uint8), encoding)
    shorter = convert.frames_to_msg(np.zeros((11, 8, 8), np.uint8), encoding)
    for data, fragment in [(longer.data, "more than" if encoding == "zstd" else "expected"),
                           (shorter.data, "expected")]:
        claimed = Frames(count=12, height=8, width=8, encoding=encoding, data=data)
        with pytest.raises(ValueError, match=fragment):
            convert.frames_into(claimed, batch[:, 1:4])
    if encoding == "zstd":
        with pytest.raises(ValueError, match="not valid zstd"):
            convert.frames_into(Frames(count=12, height=8, width=8, encoding="zstd",
                                       data=b"not zstd at all"), batch[:, 1:4])


@pytest.mark.parametrize("encoding", ["zstd", "raw"])
def test_a_score_requests_frames_are_each_rollouts_context_then_prediction(encoding):
    rng = np.random.default_rng(0)
    context = rng.integers(0, 7, (5, 3, 16, 16), dtype=np.uint8)
    predicted = rng.integers(0, 7, (5, 4, 16, 16), dtype=np.uint8)
    msg = convert.rollout_frames_to_msg(context, predicted, encoding)
    whole = convert.frames_from_msg(msg, (5, 7))
    assert np.array_equal(whole, np.concatenate([context, predicted], axis=1))
    alone = convert.frames_from_msg(convert.rollout_frames_to_msg(context, None, encoding), (5, 3))
    assert np.array_equal(alone, context)
    with pytest.raises(ValueError, match="same K rollouts"):
        convert.rollout_frames_to_msg(context, predicted[:4], encoding)
    with pytest.raises(ValueError, match="same K rollouts"):
        convert.rollout_frames_to_msg(context, predicted[..., :8], encoding)


def test_frames_passed_on_in_their_messages_score_as_one_stream():
    """The search passes the simulator's context and the forward model's predicted frames on in
    the messages they came in: the classifier reads the same K×T frames as from one stream."""
    rng = np.random.default_rng(1)
    context = rng.integers(0, 7, (5, 3, 16, 16), dtype=np.uint8)
    predicted = rng.integers(0, 7, (5, 4, 16, 16), dtype=np.uint8)
    actions = rng.random((5, 3), dtype=np.float32)
    one_stream = convert.score_request(context, predicted, None, actions)
    assert one_stream.predicted.count == 0
    expected = convert.score_frames(one_stream)
    assert np.array_equal(expected, np.concatenate([context, predicted], axis=1))
    context_msg, predicted_msg = convert.frames_to_msg(context), convert.frames_to_msg(predicted)
    for c, p in [(context_msg, predicted_msg), (context, predicted_msg), (context_msg, predicted)]:
        passed = convert.score_request(c, p, None, actions)
        assert passed.predicted.count == 20 and passed.rollouts == 5
        assert np.array_equal(convert.score_frames(passed), expected)
    alone = convert.score_request(context_msg, None, None, actions)
    assert alone.frames is context_msg and np.array_equal(convert.score_frames(alone), context)
    latents = rng.random((5, 2, 3), dtype=np.float32)
    values, shape = convert.latents_to_msg(latents)
    request = convert.score_request(context_msg, None, (values, shape, ""), actions)
    assert np.array_equal(convert.latents_of(request), latents) and not request.latents_shm
    with pytest.raises(ValueError, match="do not split into 4 rollouts"):
        convert.score_frames(convert.score_request(context_msg, predicted_msg, None, actions[:4]))
    small = convert.score_request(context_msg, convert.frames_to_msg(predicted[..., :8]), None,
                                  actions)
    with pytest.raises(ValueError, match="do not match the context"):
        convert.score_frames(small)


def test_rollout_records_written_by_hand_read_back_as_rclpy_writes_them():
    """The search writes each RolloutRecord's CDR itself (convert.rollout_record_cdr): it must
    read back as the message rclpy's serialize_message makes of the same fields, at its length,
    for every kind of record the log holds (frames in either encoding or none, latents or
    none, non-ASCII text)."""
    from phyre_msgs.msg import RolloutRecord
    rng = np.random.default_rng(0)

    def frames(count, encoding="zstd"):
        return convert.frames_to_msg(rng.integers(0, 7, (count, 8, 8)).astype(np.uint8), encoding)

    for case in range(120):
        latents = rng.random((2, int(rng.integers(1, 5)))).astype(np.float32) \
            if case % 5 == 0 else None
        fields = dict(
            task_id=f"0000{case % 7}:{case:03d}" + "é" * (case % 3), action=rng.random(3),
            model="m" * (case % 5), model_version="v1", classifier="c" * (case % 4),
            tau=int(rng.integers(0, 5)), tau_prime=int(rng.integers(0, 9)),
            context=frames(int(rng.integers(1, 4))), score=float(rng.random()),
            gt_status=int(rng.choice([-1, 1])), simulate_ms=float(rng.random() * 10),
            rollout_ms=1.5, score_ms=0.25, simulator_node="sim" * (case % 2),
            forward_model_node="fwd", classifier_node="cls" * (case % 3))
        optional = {"predicted": frames(2) if case % 2 else None,
                    "gt_frames": frames(3, "raw") if case % 3 == 0 else None}
        ours = convert.rollout_record_cdr(**fields, **optional, latents=latents)
        values, shape = convert.latents_to_msg(latents)
        reference = RolloutRecord(**fields, latents=values, latent_shape=shape,
                                  **{k: v for k, v in optional.items() if v is not None})
        reference.action = np.asarray(fields["action"], np.float32)
        theirs = serialize_message(reference)
        assert len(ours) == len(theirs), case  # (their padding bytes are left uninitialised)
        back = deserialize_message(ours, RolloutRecord)
        assert back == deserialize_message(theirs, RolloutRecord), case
        assert back.task_id == fields["task_id"] and back.score == np.float32(fields["score"])
