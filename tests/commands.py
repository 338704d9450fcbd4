"""Running steerlab's commands (``python -m steerlab.<module>``) in a subprocess, like a user."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def run_command(
    module: str, tmp_path: Path, *args: str, root: Path | None = None, timeout: int = 120
) -> subprocess.CompletedProcess:
    """``python -m steerlab.<module> args`` from ``tmp_path/cwd``, with ``STEERLAB_ROOT=root``
    (default ``tmp_path``) so Hydra's run folders and the MLflow store go there."""
    cwd = tmp_path / "cwd"
    cwd.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    env["STEERLAB_ROOT"] = str(root or tmp_path)
    return subprocess.run(
        [sys.executable, "-m", f"steerlab.{module}", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
