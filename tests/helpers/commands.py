"""Running steerlab's commands like a user: in a subprocess (``run_command``: ``python -m
steerlab.<module>``, the end-to-end path) or in this process (``run_main``: the command's
``main()`` with ``sys.argv`` set, for the many refusals whose cost would otherwise be a fresh
interpreter importing torch, Lightning and MLflow); both answer a ``CompletedProcess``.
``one_error_line`` checks a refusal."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import traceback
from pathlib import Path

import pytest

from helpers.process_state import console_handlers_on_stderr, process_state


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
    cwd.mkdir(parents=True, exist_ok=True)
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


def run_main(
    module: str,
    tmp_path: Path,
    *args: str,
    monkeypatch: pytest.MonkeyPatch,
    capfd: pytest.CaptureFixture[str],
    root: Path | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess:
    """``steerlab.<module>.main()`` in this process, set up as ``run_command`` sets up the
    subprocess: ``sys.argv`` the command line, the current folder ``tmp_path/cwd``,
    ``STEERLAB_ROOT=root`` (default ``tmp_path``), no ``MLFLOW_TRACKING_URI`` unless ``env``
    gives one. The exit code is the ``SystemExit``'s (0 when ``main()`` returns); an exception
    that escapes is written to stderr as a traceback with exit code 1, as Python does. Hydra's
    global state, logging, the environment and the random generators are restored after."""
    main = importlib.import_module(f"steerlab.{module}").main
    cwd = tmp_path / "cwd"
    cwd.mkdir(parents=True, exist_ok=True)
    monkeypatch.chdir(cwd)
    argv = [str(Path(sys.modules[main.__module__].__file__)), *args]  # as ``python -m`` has it
    monkeypatch.setattr(sys, "argv", list(argv))
    monkeypatch.setenv("STEERLAB_ROOT", str(root or tmp_path))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    # Hydra re-raises its composition errors instead of printing them (exit 1) when it sees a
    # trace function (a debugger; coverage on Python 3.11): the user's view needs the printing
    monkeypatch.setattr("hydra._internal.utils.is_under_debugger", lambda: False)
    for key, value in (env or {}).items():
        monkeypatch.setenv(key, value)
    capfd.readouterr()  # what earlier steps of the test printed is not the command's
    code: int | str | None = 0
    with process_state(), console_handlers_on_stderr():
        try:
            main()
        except SystemExit as stop:
            code = stop.code
        except Exception:  # a crash, as the interpreter reports it
            traceback.print_exc()
            code = 1
    out, err = capfd.readouterr()
    if isinstance(code, str):  # sys.exit("message"): the message on stderr, exit code 1
        err, code = err + code + "\n", 1
    return subprocess.CompletedProcess(argv, 0 if code is None else code, out, err)


def one_error_line(proc: subprocess.CompletedProcess, *names: str) -> str:
    """A command's refusal of something the user can fix: exit code 2 and stderr exactly one
    ``steerlab: error:`` line, no traceback, naming each of ``names`` (the option, file or
    value at fault). Returns the line."""
    assert proc.returncode == 2, f"exit code {proc.returncode}:\n{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("steerlab: error: "), proc.stderr[-3000:]
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]
