"""Nodes keep freed memory for their next batch (ros_glue.services.keep_freed_memory): a second
40 MB batch array lands in pages the first one used, not in fresh ones."""
import subprocess
import sys

import pytest

PROBE = """
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from ros_glue.services import keep_freed_memory
    assert keep_freed_memory()
batch = np.ones(40 << 20, np.uint8)  # a batch of 50 oracle rollouts' frames, then freed
del batch
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
batch = np.ones(40 << 20, np.uint8)
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults_of_second_batch(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True,
                         timeout=60, check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="mallopt is glibc's")
def test_a_second_large_batch_reuses_the_first_ones_pages():
    fresh = _faults_of_second_batch("default")
    assert fresh >= (40 << 20) // (2 << 20)  # a fault per page at least, huge pages (2 MB) or not
    assert _faults_of_second_batch("keep") * 10 < fresh
