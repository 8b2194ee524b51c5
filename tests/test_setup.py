"""The one-command set-up is idempotent: after `make setup`, nothing is out of date."""
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_setup_is_up_to_date_after_make_setup():
    # `make -q` exits 0 only when every stamp is newer than what it depends on, i.e. a second
    # `make setup` would run no command at all.
    proc = subprocess.run(["make", "-q", "setup"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, "make setup would redo work: " + proc.stdout + proc.stderr
