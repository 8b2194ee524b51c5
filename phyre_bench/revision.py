"""The git revision of this checkout, stamped on every report, data set and checkpoint."""
from __future__ import annotations

import subprocess
from pathlib import Path


def git_revision() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
