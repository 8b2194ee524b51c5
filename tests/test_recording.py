"""The MCAP log read back: whole, without its summary, cut mid-chunk, and a file that is no log."""
import subprocess
import sys

import pytest

from search_node.recording import McapRecorder, read_messages

TOPIC, TYPE = "/search/rollouts", "phyre_msgs/msg/RolloutRecord"


def _log(path, count: int):
    recorder = McapRecorder(path)
    payloads = [bytes([i % 251]) * (2000 + i) for i in range(count)]
    for i, payload in enumerate(payloads):
        recorder.write(TOPIC, TYPE, payload, 1_000 + i)
        if i % 10 == 9:
            recorder.flush()  # chunks end here, as the search node flushes after every task
    return recorder, payloads


def test_a_whole_log_reads_back_in_order(tmp_path):
    recorder, payloads = _log(tmp_path / "whole.mcap", 40)
    recorder.close()
    cut = []
    assert [m[2] for m in read_messages(tmp_path / "whole.mcap", TOPIC, cut.append)] == payloads
    assert cut == []


def test_a_log_without_summary_or_cut_short_reads_up_to_its_last_complete_record(tmp_path):
    recorder, payloads = _log(tmp_path / "open.mcap", 40)
    recorder.flush()  # a killed writer: no summary, no footer
    data = (tmp_path / "open.mcap").read_bytes()
    cut = []
    assert [m[2] for m in read_messages(tmp_path / "open.mcap", TOPIC, cut.append)] == payloads
    assert len(cut) == 1 and "40 messages" in cut[0]
    (tmp_path / "half.mcap").write_bytes(data[:len(data) // 2])
    cut = []
    read = [m[2] for m in read_messages(tmp_path / "half.mcap", TOPIC, cut.append)]
    assert 0 < len(read) < len(payloads) and read == payloads[:len(read)]
    assert len(cut) == 1 and f"{len(read)} messages" in cut[0]
    recorder.close()


@pytest.mark.parametrize("content", [b"", b"root:x:0:0:root:/root:/bin/bash\n"])
def test_a_file_that_is_no_mcap_log_gets_one_line(tmp_path, content):
    path = tmp_path / "not.mcap"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="not an MCAP log"):
        list(read_messages(path))
    for command in (["fpa", str(path)], ["replay", str(path), "--out", str(tmp_path / "r")]):
        proc = subprocess.run([sys.executable, "-m", "phyre_ros.cli", *command],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
            f"phyre-ros {command[0]}: error: {path} is not an MCAP log"]
