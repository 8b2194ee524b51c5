"""A live view of a running search for Foxglove (issue 18): the pictures the log records for viewers,
served as they are made over the Foxglove WebSocket protocol (``foxglove-sdk``).

The same channels as the log: ``/search/rollout_image`` (``foxglove.CompressedImage``, the PNG of a
rollout: context, prediction, truth) and ``/search/rollout_info`` (``foxglove.Log``, the line that
names it). The server binds to 127.0.0.1 unless asked otherwise: DDS keeps a graph on this host by
default, and so does its view. Open it in the Foxglove app with *Open connection* → *Foxglove
WebSocket* → ``ws://localhost:PORT``.

Plain Python (no rclpy): the search node starts one when its ``live_port`` parameter is set.
"""
from __future__ import annotations

import foxglove
from foxglove import messages
from foxglove.channels import CompressedImageChannel, LogChannel

IMAGE_TOPIC = "/search/rollout_image"
INFO_TOPIC = "/search/rollout_info"



class LiveView:
    def __init__(self, port: int, host: str = "127.0.0.1"):
        # Channels first: a client that connects is told of them at once (advertise).
        self._images = CompressedImageChannel(IMAGE_TOPIC)
        self._infos = LogChannel(INFO_TOPIC)
        self._server = foxglove.start_server(name="phyre-ros search", host=host, port=port)
        self.port = self._server.port

    def show(self, png: bytes, label: str, task_id: str, stamp_ns: int) -> None:
        """One rollout's picture and line, at ``stamp_ns`` (the log's time for it)."""
        stamp = messages.Timestamp(sec=stamp_ns // 10 ** 9, nsec=stamp_ns % 10 ** 9)
        self._images.log(messages.CompressedImage(timestamp=stamp, frame_id=task_id, data=png,
                                                  format="png"), log_time=stamp_ns)
        self._infos.log(messages.Log(timestamp=stamp, level=messages.LogLevel.Info, message=label,
                                     name="search"), log_time=stamp_ns)

    def close(self) -> None:
        self._server.stop()
