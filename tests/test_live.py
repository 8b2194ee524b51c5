"""`phyre-ros launch --live`: while a run goes on, a WebSocket client that speaks Foxglove's protocol
(``foxglove.sdk.v1``: serverInfo, advertise, subscribe, binary message data) receives each recorded
rollout's picture and line, and they are the ones the run's log holds."""
import io
import json
import socket
import struct
import threading

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from phyre_ros.graph import LaunchConfig, run_launch
from search_node.live import IMAGE_TOPIC, INFO_TOPIC

pytestmark = pytest.mark.slow  # real node processes

WAIT_S = 60.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = buf[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def _protobuf_fields(buf: bytes) -> dict[int, object]:
    """The top-level fields of a protobuf message, by number (the first of each): enough to read
    foxglove.CompressedImage and foxglove.Log without their generated classes."""
    fields, i = {}, 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 2:
            size, i = _varint(buf, i)
            value, i = buf[i:i + size], i + size
        else:  # fixed 64 or 32 bits
            size = 8 if wire == 1 else 4
            value, i = buf[i:i + size], i + size
        fields.setdefault(number, value)
    return fields


class FoxgloveClient:
    """Connects, learns the channels from advertise, subscribes to both, and keeps every message
    it receives until the server goes away."""

    def __init__(self, port: int):
        self.port = port
        self.subscribed = threading.Event()
        self.messages: dict[str, list[bytes]] = {IMAGE_TOPIC: [], INFO_TOPIC: []}
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        topics = {}
        with connect(f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"],
                     open_timeout=WAIT_S) as ws:
            try:
                while len(topics) < 2:
                    message = json.loads(ws.recv(timeout=WAIT_S))
                    if message["op"] == "advertise":
                        topics.update({c["id"]: c["topic"] for c in message["channels"]
                                       if c["topic"] in self.messages})
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": channel, "channelId": channel} for channel in topics]}))
                self.subscribed.set()
                while True:
                    message = ws.recv(timeout=WAIT_S)
                    if isinstance(message, bytes) and message[0] == 1:  # message data
                        subscription = struct.unpack_from("<I", message, 1)[0]
                        self.messages[topics[subscription]].append(message[13:])
            except (ConnectionClosed, TimeoutError):  # the run's end closes the server
                pass


def test_a_foxglove_client_receives_the_rollouts_pictures_while_the_run_goes_on(tmp_path):
    from PIL import Image
    port = _free_port()
    clients = []

    def graph_up(description, path):
        # The search node serves from its start: subscribe before the evaluation begins.
        search = next(n for n in description["nodes"] if n["kind"] == "search")
        assert search["live_port"] == port
        clients.append(FoxgloveClient(port))
        assert clients[0].subscribed.wait(WAIT_S), "no channels were advertised"

    result = run_launch(LaunchConfig(out=tmp_path / "run", tasks_per_template=1, k=40,
                                     live_port=port), graph_up)
    client = clients[0]
    client.thread.join(WAIT_S)
    assert not client.thread.is_alive()
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(result.mcap_path, "rb") as f:
        logged = [(c.topic, d) for _, c, _, d in
                  make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
                  if c.topic in (IMAGE_TOPIC, INFO_TOPIC)]
    pictures = {bytes(d.data): d.header.frame_id for topic, d in logged if topic == IMAGE_TOPIC}
    lines = {d.data for topic, d in logged if topic == INFO_TOPIC}
    images = [_protobuf_fields(m) for m in client.messages[IMAGE_TOPIC]]
    assert len(images) == len(pictures) > 0  # every picture of the run, live
    for fields in images:  # foxglove.CompressedImage: data 2, format 3, frame_id 4
        assert fields[3] == b"png" and pictures[bytes(fields[2])] == fields[4].decode()
        codes = np.array(Image.open(io.BytesIO(fields[2])))
        assert codes.shape[0] > 256 and codes.max() <= 7  # colour codes and the gap
    texts = {_protobuf_fields(m)[3].decode() for m in client.messages[INFO_TOPIC]}  # Log.message
    assert texts == lines
