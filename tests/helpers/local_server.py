"""A local HTTP server of a test (``mlflow server``, ``mlflow ui``, ``mlflow models serve``):
a free port on 127.0.0.1, the process in its own session, up when a URL answers, stopped with
its whole process group."""

from __future__ import annotations

import os
import socket
import subprocess
import time
import urllib.error
import urllib.request
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import pytest


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def local_server(
    command: Sequence[str],
    ready_url: str,
    log_path: Path,
    timeout_s: float,
    *,
    env: dict[str, str] | None = None,
    cwd: Path | None = None,
) -> Iterator[subprocess.Popen]:
    """Run ``command`` (its output in ``log_path``) until the block ends; the block starts once
    ``ready_url`` answers. The test fails, with the log's tail, when the process exits first or
    ``timeout_s`` passes."""
    with open(log_path, "w") as log:
        proc = subprocess.Popen(
            list(command),
            cwd=cwd,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its workers are stopped with it
        )
        try:
            _wait_until_up(proc, ready_url, log_path, timeout_s)
            yield proc
        finally:
            stop(proc)


def _wait_until_up(proc: subprocess.Popen, url: str, log_path: Path, timeout_s: float) -> None:
    start = time.monotonic()
    while True:
        if proc.poll() is not None:
            pytest.fail(f"{url}: the server exited ({proc.returncode}):\n{tail(log_path)}")
        try:
            with urllib.request.urlopen(url, timeout=2) as resp:
                if resp.status == 200:
                    print(f"{url} up in {time.monotonic() - start:.1f} s")
                    return
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            pass
        if time.monotonic() - start > timeout_s:
            pytest.fail(f"{url}: no answer after {timeout_s} s:\n{tail(log_path)}")
        time.sleep(0.25)


def tail(log_path: Path) -> str:
    return Path(log_path).read_text()[-3000:]


def stop(proc: subprocess.Popen) -> None:
    """Stop the server's process group (``start_new_session``): TERM, then KILL."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, 15)
        proc.wait(20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        proc.wait(20)
    except ProcessLookupError:
        pass
