"""The phyre_msgs interface package is built and installed into the venv by `make setup`."""
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message


def test_simulate_service_types_round_trip():
    from phyre_msgs.msg import Frames
    from phyre_msgs.srv import Simulate
    req = Simulate.Request(task_id="00003:012", actions=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], stride=60,
                           need_frames=True)
    back = deserialize_message(serialize_message(req), Simulate.Request)
    assert back.task_id == "00003:012" and np.allclose(back.actions, req.actions)
    frames = np.random.RandomState(0).randint(0, 7, (2, 256, 256)).astype(np.uint8)
    msg = Frames(count=2, height=256, width=256, data=frames.tobytes())
    res = Simulate.Response(success=True, statuses=[1, -1], frames=[msg])
    back = deserialize_message(serialize_message(res), Simulate.Response)
    decoded = np.frombuffer(bytes(back.frames[0].data), np.uint8).reshape(2, 256, 256)
    assert np.array_equal(decoded, frames) and list(back.statuses) == [1, -1]
