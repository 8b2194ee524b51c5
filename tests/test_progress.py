"""What a resumed evaluation starts from (search_node/progress.py), without ROS."""
import numpy as np
import pytest

from search_node.progress import ProgressLog, read_progress, to_resume

CONFIG = {"k": 3, "tau_primes": [0, 10]}


def _unfinished(tmp_path):
    log = ProgressLog(tmp_path, CONFIG, fresh=True)
    log.task_done("00000:000", {0: np.array([0.5, -np.inf, 0.25]), 10: np.array([1.0, 2.0, 3.0])})
    log.close()
    (tmp_path / "rollouts.mcap").write_bytes(b"")
    return tmp_path


def test_an_unfinished_evaluation_resumes_with_its_exact_scores(tmp_path):
    done = to_resume(_unfinished(tmp_path), [tmp_path], CONFIG)
    assert list(done) == ["00000:000"]
    assert done["00000:000"][0].tolist() == [0.5, -np.inf, 0.25]


def test_nothing_is_resumed_from_a_finished_or_logless_run_or_a_torn_line(tmp_path):
    assert to_resume(tmp_path, [tmp_path], CONFIG) == {}  # nothing there
    _unfinished(tmp_path)
    with open(tmp_path / "progress.jsonl", "a") as f:
        f.write('{"task_id": "00000:001", "sco')  # a crash while writing this line
    assert list(read_progress(tmp_path)[1]) == ["00000:000"]
    (tmp_path / "report.json").write_text("{}")
    assert to_resume(tmp_path, [tmp_path], CONFIG) == {}  # finished: a new run replaces it
    (tmp_path / "report.json").unlink()
    (tmp_path / "rollouts.mcap").unlink()
    assert to_resume(tmp_path, [tmp_path], CONFIG) == {}  # its log is gone


def test_another_configs_unfinished_evaluation_is_refused(tmp_path):
    with pytest.raises(ValueError, match="another configuration"):
        to_resume(_unfinished(tmp_path), [tmp_path], {**CONFIG, "k": 4})
