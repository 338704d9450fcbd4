"""Running steerlab's commands (``python -m steerlab.<module>``) in a subprocess, like a user."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def run_command(
    module: str,
    tmp_path: Path,
    *args: str,
    root: Path | None = None,
    timeout: int = 120,
    max_file_bytes: int | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess:
    """``python -m steerlab.<module> args`` from ``tmp_path/cwd``, with ``STEERLAB_ROOT=root``
    (default ``tmp_path``) so Hydra's run folders and the MLflow store go there.

    ``max_file_bytes``: the largest file the command may write (``RLIMIT_FSIZE``, as
    ``ulimit -f``); a longer write fails with ``EFBIG``, like a write onto a full disk.
    ``env``: more environment variables (e.g. ``MLFLOW_TRACKING_URI``)."""
    cwd = tmp_path / "cwd"
    cwd.mkdir(exist_ok=True)
    full_env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    full_env["STEERLAB_ROOT"] = str(root or tmp_path)
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", f"steerlab.{module}", *args],
        cwd=cwd,
        env=full_env,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=None if max_file_bytes is None else _file_size_limit(max_file_bytes),
    )


def _file_size_limit(limit: int):
    def apply() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply
