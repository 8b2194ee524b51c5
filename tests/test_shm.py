"""Fast DDS shared-memory segments of dead participants are removed; live and new ones stay."""
import fcntl
import os

from phyre_ros.launch import remove_stale_shm_segments


def _segment(directory, name, age_s):
    for path in (directory / name, directory / f"{name}_el"):
        path.write_bytes(b"x")
        os.utime(path, (path.stat().st_atime - age_s, path.stat().st_mtime - age_s))
    return directory / name


def test_only_segments_whose_lock_nobody_holds_are_removed(tmp_path):
    dead = _segment(tmp_path, "fastrtps_00000000000000aa", 600)
    live = _segment(tmp_path, "fastrtps_00000000000000bb", 600)
    young = _segment(tmp_path, "fastrtps_00000000000000cc", 0)
    other = _segment(tmp_path, "fastrtps_port7411", 600)  # not a participant's segment
    with open(f"{live}_el", "rb") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        assert remove_stale_shm_segments(tmp_path) == 1
    assert not dead.exists() and not os.path.exists(f"{dead}_el")
    assert live.exists() and young.exists() and other.exists()
