"""The MLflow UI pictures of docs/reviewing-results.md, made from scratch:

    python scripts/mlflow_screenshots.py [--out docs/images] [--work DIR] [--seeds 0]
                                         [--budget standard]

1. trains Table 1 at ``budget=standard`` (6 epochs of the standard data set, one run per loss
   and seed: the runs a user compares) into a new store under ``--work`` (a temporary folder
   by default);
2. starts ``mlflow ui`` on it (127.0.0.1, a free port);
3. loads three pages in headless Chromium (Debian's ``chromium``, driven by Playwright:
   ``pip install -e ".[docs]"``; no browser download) and saves them as PNG:
   ``mlflow_runs_table.png`` (the experiment's runs table), ``mlflow_compare_runs.png`` (its
   chart view filtered to ``val/``: the validation curves of every run side by side),
   ``mlflow_run_metrics.png`` (one run's loss curves).

The addresses are steerlab's own (``steerlab.runs.tracking.ui_address``): the model-training
view of MLflow 3's UI. About 8 minutes on 2 idle CPU cores (``--budget smoke``: 1 minute, flat
curves, for checking the script only).
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from mlflow import MlflowClient

from steerlab.runs.tracking import ui_address

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT = "table1"
VIEWPORT = {"width": 1500, "height": 1000}
SETTLE_MS = 5000


def train(work: Path, seeds: str, budget: str) -> str:
    """Table 1 at ``budget`` into ``work``; the store's URI."""
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    env["STEERLAB_ROOT"] = str(work)
    cmd = [
        sys.executable, "-m", "steerlab.train", "-m", f"experiment={EXPERIMENT}",
        f"budget={budget}", f"seed={seeds}", "closed_loop.enabled=false",
    ]  # fmt: skip
    print("training:", " ".join(cmd[1:]), flush=True)
    subprocess.run(cmd, cwd=work, env=env, check=True, stdout=subprocess.DEVNULL)
    return f"sqlite:///{work / 'outputs' / 'mlflow.db'}"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_ui(uri: str, log: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", uri,
         "-h", "127.0.0.1", "-p", str(port)],
        stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 180
    while True:
        try:
            with urllib.request.urlopen(f"{base}/health", timeout=2):
                return proc, base
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"mlflow ui did not start:\n{log.read_text()[-2000:]}") from None
            time.sleep(1)


def screenshots(browser: str, shots: list[tuple[str, str, str | None, Path]]) -> None:
    """Each ``(address, text, chart filter, file)``: the page in headless Chromium (driven by
    Playwright) once ``text`` shows, the MLflow Assistant panel closed, the charts filtered,
    saved as PNG."""
    from playwright.sync_api import sync_playwright  # pip install -e ".[docs]"

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=browser, args=["--no-sandbox"])
        page = chromium.new_page(viewport=VIEWPORT)
        for url, text, charts, path in shots:
            page.goto(url)
            page.get_by_text(text).first.wait_for(timeout=120_000)  # the UI polls: no "idle"
            page.wait_for_timeout(SETTLE_MS)
            close = page.get_by_role("button", name="Close", exact=True)
            if close.count():
                close.first.click()
            if charts:
                page.get_by_placeholder("Search metric charts").fill(charts)
                page.wait_for_timeout(SETTLE_MS)
            page.screenshot(path=str(path))
            print(f"{path} <- {url}", flush=True)
        chromium.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    parser.add_argument("--work", type=Path, default=None, help="default: a temporary folder")
    parser.add_argument("--seeds", default="0", help="seeds of the sweep, e.g. 0,1")
    parser.add_argument("--budget", default="standard", help="the sweep's budget= option")
    args = parser.parse_args()
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        raise SystemExit("needs Debian's chromium (apt-get install chromium)")
    work = args.work or Path(tempfile.mkdtemp(prefix="steerlab_screens_"))
    work.mkdir(parents=True, exist_ok=True)
    uri = train(work, args.seeds, args.budget)
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name(EXPERIMENT)
    runs = client.search_runs([exp.experiment_id], order_by=["attributes.run_name ASC"])
    args.out.mkdir(parents=True, exist_ok=True)
    proc, base = start_ui(uri, work / "mlflow_ui.log")
    try:
        table = ui_address(exp.experiment_id, base=base)
        charts = f"{table}&compareRunsMode=CHART"
        run, name = runs[-1], runs[0].info.run_name
        run_page = ui_address(exp.experiment_id, run.info.run_id, base, "model-metrics")
        screenshots(
            browser,
            [
                (table, name, None, args.out / "mlflow_runs_table.png"),
                (charts, name, "val/", args.out / "mlflow_compare_runs.png"),
                (run_page, run.info.run_name, "loss", args.out / "mlflow_run_metrics.png"),
            ],
        )
    finally:
        os.killpg(proc.pid, 15)
        proc.wait(timeout=30)
    print(f"store: {uri}")


if __name__ == "__main__":
    main()
