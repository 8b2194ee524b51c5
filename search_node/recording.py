"""MCAP logs of rollouts (ROS 2 profile): ``ros2msg`` schemas with full definitions, ``cdr`` messages,
zstd chunks, plus a minimal rosbag2 ``metadata.yaml`` beside the file.

The recorder takes messages already serialised to CDR (the ROS adapter does that with rclpy), so this
module needs no rclpy; readers get the raw bytes back with their type name.
"""
from __future__ import annotations

import itertools
import os
import re
import struct
import sys
import time
from pathlib import Path
from typing import Callable

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
RULE = "=" * 80
ROLLOUT_TOPIC = "/search/rollouts"  # every rollout of a run's rollouts.mcap
MCAP_MAGIC = b"\x89MCAP0\r\n"  # what every MCAP file starts with
RECORD_TYPE = "phyre_msgs/msg/RolloutRecord"
# Beside each rollout whose predicted frames the log holds, for viewers such as Foxglove: a picture
# of it (context, prediction, truth; header.frame_id = its task) and a line naming it, at the
# record's log time, so scrubbing the timeline steps through rollouts.
IMAGE_TOPIC, IMAGE_TYPE = "/search/rollout_image", "sensor_msgs/msg/CompressedImage"
INFO_TOPIC, INFO_TYPE = "/search/rollout_info", "std_msgs/msg/String"


def _share_dirs() -> list[Path]:
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) + [sys.prefix]
    return [Path(p) / "share" for p in prefixes if p]


def msg_text(type_name: str) -> str:
    """The .msg source of 'pkg/msg/Type' (or 'pkg/Type') from the installed share directories."""
    pkg, _, name = type_name.replace("/msg/", "/").partition("/")
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.exists():
            return path.read_text()
    raise FileNotFoundError(f"no message definition for {type_name} under AMENT_PREFIX_PATH")


def full_definition(type_name: str) -> str:
    """The root definition, then every dependency once, separated as rosbag2 does."""
    pkg = type_name.split("/")[0]
    root = msg_text(type_name)
    parts, seen, queue = [root], set(), [(pkg, root)]
    while queue:
        current_pkg, text = queue.pop(0)
        for line in text.splitlines():
            line = line.split("#")[0].strip()
            if not line:
                continue
            field_type = re.sub(r"\[.*\]$", "", line.split()[0])
            if field_type in PRIMITIVES or field_type.startswith(("string<", "wstring<")):
                continue
            dep = field_type if "/" in field_type else f"{current_pkg}/{field_type}"
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = msg_text(dep)
            parts.append(f"{RULE}\nMSG: {dep}\n{dep_text}")
            queue.append((dep.split("/")[0], dep_text))
    return "\n".join(parts)


def rollout_label(record) -> str:
    """The line beside a rollout's picture (``INFO_TOPIC``), from its RolloutRecord: its task
    first, where the search node's ``task_of`` reads it when a log is resumed."""
    x, y, r = record.action
    truth = {1: "solved", -1: "not solved"}.get(record.gt_status, "?")
    return (f"{record.task_id} action ({x:.3f}, {y:.3f}, {r:.3f}) score {record.score:.4f} "
            f"by {record.model} + {record.classifier}, tau={record.tau} tau'={record.tau_prime}, "
            f"true outcome {truth}")


class McapRecorder:
    """Write CDR messages to an MCAP file; ``close()`` adds metadata.yaml beside it."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="phyre-ros")
        self._channels: dict[str, tuple[int, str]] = {}
        self._counts: dict[str, int] = {}
        self._first = self._last = None

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int | None = None) -> None:
        if topic not in self._channels:
            schema = self._writer.register_schema(type_name, "ros2msg",
                                                  full_definition(type_name).encode())
            channel = self._writer.register_channel(topic, "cdr", schema)
            self._channels[topic] = (channel, type_name)
            self._counts[topic] = 0
        stamp = log_time_ns if log_time_ns is not None else time.time_ns()
        self._first = stamp if self._first is None else min(self._first, stamp)
        self._last = stamp if self._last is None else max(self._last, stamp)
        self._writer.add_message(self._channels[topic][0], log_time=stamp, data=cdr,
                                 publish_time=stamp, sequence=self._counts[topic])
        self._counts[topic] += 1

    def flush(self) -> None:
        """Everything written so far to disk (its chunk finished, the file synced): a crash after
        this loses none of it."""
        self._writer.flush()
        self._file.flush()
        os.fsync(self._file.fileno())

    @classmethod
    def resume(cls, path: Path | str, keep: Callable[[str, bytes], bool]
               ) -> tuple[McapRecorder, int]:
        """(a recorder on ``path`` that starts with the messages ``keep(type_name, cdr)`` accepts
        of the log already there, how many it kept). The old log may be cut short by a crash: whatever is
        intact is read. It stays untouched until the new one holds everything kept."""
        path = Path(path)
        recorder = cls(path.with_name(path.name + ".resuming"))
        kept = 0
        for topic, type_name, cdr, log_time in intact_messages(path):
            if keep(type_name, cdr):
                recorder.write(topic, type_name, cdr, log_time)
                kept += 1
        recorder.flush()
        os.replace(recorder.path, path)  # the open file goes on under its new name
        recorder.path = path
        return recorder, kept

    def add_metadata(self, name: str, values: dict) -> None:
        """A named string map in the MCAP file (e.g. the run's config), read by ``read_metadata``."""
        self._writer.add_metadata(name, {k: str(v) for k, v in values.items()})

    def close(self) -> None:
        self._writer.finish()
        self._file.close()
        self._write_metadata()

    def _write_metadata(self) -> None:
        # rosbag2's bagfile information, version 5 layout, for tools that want it.
        start = self._first or 0
        duration = (self._last or 0) - start
        topics = "".join(
            f"    - topic_metadata:\n        name: {topic}\n        type: {type_name}\n"
            f"        serialization_format: cdr\n        offered_qos_profiles: ''\n"
            f"      message_count: {self._counts[topic]}\n"
            for topic, (_, type_name) in self._channels.items())
        (self.path.parent / "metadata.yaml").write_text(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
            f"  relative_file_paths:\n    - {self.path.name}\n"
            f"  duration:\n    nanoseconds: {duration}\n"
            f"  starting_time:\n    nanoseconds_since_epoch: {start}\n"
            f"  message_count: {sum(self._counts.values())}\n"
            f"  topics_with_message_count:\n{topics}"
            "  compression_format: ''\n  compression_mode: ''\n")


def read_messages(path: Path | str, topic: str | None = None, on_cut=None):
    """Yield (topic, type name, CDR bytes, log time ns) in log-time order. A log without its
    summary (its writer was killed, or the file was cut) is read in file order up to its last
    complete record, and ``on_cut(message)`` hears of it; a file that is not an MCAP log is a
    ValueError."""
    with open(path, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ValueError(f"{path} is not an MCAP log")
        f.seek(0)
        try:
            reader = make_reader(f)
            messages = reader.iter_messages(topics=[topic] if topic else None, log_time_order=True)
            first = next(messages, None)  # a missing or torn summary shows here
        except (McapError, EOFError, ValueError, OSError, struct.error):
            read = 0
            for message in intact_messages(path):
                if topic is None or message[0] == topic:
                    read += 1
                    yield message
            if on_cut:
                on_cut(f"{path} has no intact summary (its writer was stopped, or the file is cut "
                       f"short): read {read} messages up to its last complete record")
            return
        if first is None:
            return
        for schema, channel, message in itertools.chain([first], messages):
            yield channel.topic, schema.name, message.data, message.log_time


def intact_messages(path: Path | str):
    """Yield (topic, type name, CDR bytes, log time ns) of every message of a log in file order, up
    to where it ends or breaks off (a log whose writer was killed has no summary and may end in
    a torn chunk)."""
    schemas, channels = {}, {}
    with open(path, "rb") as f:
        records = StreamReader(f).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError, OSError, struct.error):
                return  # the torn end of a killed run's log
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, record.schema_id)
            elif isinstance(record, Message):
                topic, schema_id = channels[record.channel_id]
                yield topic, schemas[schema_id], record.data, record.log_time


def read_metadata(path: Path | str, name: str) -> dict:
    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == name:
                return dict(record.metadata)
    raise KeyError(f"{path} has no metadata record {name!r}")
