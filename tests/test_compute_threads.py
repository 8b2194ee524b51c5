"""Every thread of a process started with ``ros_glue.services.compute_environment(1)`` computes on
one OpenMP thread, where ``torch.set_num_threads(1)`` holds only for the thread that calls it: a
thread started later (a node's executor thread, a search stage's) would run torch's operators on
one OpenMP thread per core. Nodes start with this environment, and so does ``bench/rank_speed.py``
for its in-process runs."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ros_glue.services import compute_environment

LIBGOMP = Path(torch.__file__).parent / "lib" / "libgomp.so.1"  # the OpenMP that torch calls

PROBE = f"""
import ctypes, threading
import torch
torch.set_num_threads(1)
omp = ctypes.CDLL({str(LIBGOMP)!r})
seen = []
worker = threading.Thread(target=lambda: seen.append(omp.omp_get_max_threads()))
worker.start()
worker.join()
print(omp.omp_get_max_threads(), seen[0])
"""


def _threads(environment: dict) -> tuple[int, int]:
    """(the main thread's, a later thread's) OpenMP threads in a process with ``environment``."""
    out = subprocess.run([sys.executable, "-c", PROBE], env=environment, capture_output=True,
                         text=True, timeout=120, check=True)
    main, later = out.stdout.split()
    return int(main), int(later)


@pytest.mark.skipif(not LIBGOMP.exists(), reason="this torch does not use GNU OpenMP")
def test_every_thread_of_a_compute_process_computes_on_one_thread():
    bare = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    cores = len(os.sched_getaffinity(0))  # OpenMP's default: the cores this process may use
    if cores > 1:  # what the environment is for: set_num_threads stays in its thread
        assert _threads(bare) == (1, cores)
    assert _threads({**bare, **compute_environment(1)}) == (1, 1)
    assert _threads({**bare, **compute_environment(2)}) == (1, 2)
