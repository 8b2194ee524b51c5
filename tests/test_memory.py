"""Nodes keep freed memory for their next batch (ros_glue.services.keep_freed_memory, and the
environment the launcher starts nodes with): a second large batch array lands in pages the first one
used, not in fresh ones, also in a thread (where a node's callbacks run)."""
import os
import subprocess
import sys

import pytest

PROBE = """
import resource, sys, threading
import numpy as np
if sys.argv[1] == "keep":
    from ros_glue.services import keep_freed_memory
    assert keep_freed_memory()
size = int(sys.argv[2])

def second_batch_faults():
    batch = np.ones(size, np.uint8)  # a batch's array, then freed
    del batch
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    batch = np.ones(size, np.uint8)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)

if sys.argv[3] == "late thread":  # a thread allocated before the one that works
    early = threading.Thread(target=lambda: np.ones(size, np.uint8))
    early.start()
    early.join()
if sys.argv[3] != "main":
    worker = threading.Thread(target=second_batch_faults)
    worker.start()
    worker.join()
else:
    second_batch_faults()
"""
BATCH = 40 << 20  # a batch of 50 oracle rollouts' frames
# A Conv3D-Pixel batch's one-hot input is 75-150 MB: more than the 64 MB that glibc lets the heap of
# a thread other than the main one grow to.
THREAD_BATCH = 100 << 20


def _faults_of_second_batch(mode: str, size: int, where: str) -> int:
    env = None
    if mode == "node":  # no call in the process: the environment a launched node starts with
        from phyre_ros.launch import NodeSpec
        env = NodeSpec("probe", "sim").environment(dict(os.environ))
    out = subprocess.run([sys.executable, "-c", PROBE, mode, str(size), where], env=env,
                         capture_output=True, text=True, timeout=60, check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="mallopt is glibc's")
@pytest.mark.parametrize("mode, size, where", [("keep", BATCH, "main"),
                                              ("keep", THREAD_BATCH, "thread"),
                                              ("node", THREAD_BATCH, "late thread")])
def test_a_second_large_batch_reuses_the_first_ones_pages(mode, size, where):
    fresh = _faults_of_second_batch("default", size, where)
    assert fresh >= size // (2 << 20)  # a fault per page at least, huge pages (2 MB) or not
    assert _faults_of_second_batch(mode, size, where) * 10 < fresh
