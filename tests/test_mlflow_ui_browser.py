"""The MLflow UI as a user opens it: ``mlflow ui`` (127.0.0.1) over a store holding a finished
steerlab run, the experiment's address that steerlab prints loaded in headless Chromium
(Debian's ``chromium``); the rendered page lists the run, not MLflow's GenAI onboarding."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from helpers.local_server import free_port, local_server
from mlflow import MlflowClient

from steerlab.runs.contract import EXPERIMENT_KIND, TAG_EXPERIMENT_KIND
from steerlab.runs.tracking import tracked_run, ui_address

BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")
GENAI_ONBOARDING = "Send your first trace"
RUN_NAME = "sim-steeringloss2-conv3-s7"
#: seconds for ``mlflow ui`` to answer /health (about 20 s on 2 busy cores)
START_TIMEOUT_S = 180


def _rendered(url: str) -> str:
    """The DOM of ``url`` after headless Chromium ran its scripts (and their requests)."""
    proc = subprocess.run(
        [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=30000",
         "--dump-dom", url],
        capture_output=True,
        text=True,
        timeout=180,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


@pytest.fixture
def ui(tmp_path):
    """``(base_url, experiment_id, run_id)``: ``mlflow ui`` over a store with one finished run
    made the way steerlab makes runs (``runs.tracking``)."""
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    with tracked_run(uri, "table2", RUN_NAME, artifact_location=tmp_path / "art") as run:
        run.log_metrics({"test/acc@5": 0.8, "test/sd": 9.5})
        run.log_params({"loss": "steeringloss2", "fusion": "conv3"})
    exp_id = MlflowClient(uri).get_run(run.run_id).info.experiment_id
    base = f"http://127.0.0.1:{free_port()}"
    with local_server(
        [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", uri,
         "-h", "127.0.0.1", "-p", base.rsplit(":", 1)[1]],
        f"{base}/health",
        tmp_path / "ui.log",
        START_TIMEOUT_S,
    ):  # fmt: skip
        yield base, exp_id, run.run_id, uri


@pytest.mark.skipif(BROWSER is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_the_experiment_page_opens_on_its_training_runs(ui):
    base, exp_id, run_id, uri = ui
    exp = MlflowClient(uri).get_experiment(exp_id)
    assert exp.tags[TAG_EXPERIMENT_KIND] == EXPERIMENT_KIND
    dom = _rendered(ui_address(exp_id, base=base))
    assert RUN_NAME in dom
    assert GENAI_ONBOARDING not in dom
    run_page = _rendered(ui_address(exp_id, run_id, base=base))
    assert RUN_NAME in run_page and GENAI_ONBOARDING not in run_page
