"""The HTML report as a browser renders it: headless Chromium (Debian's ``chromium``) loads the
page offline and the rendered DOM has every table row and every figure, drawn from data URIs."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest
from helpers.report_store import fill_store
from test_review_notebook import metrics

from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.reporting.make import make_report

BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(BROWSER is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_report_page_renders_rows_and_figures_in_headless_chromium(tmp_path, mlflow_store):
    uri = mlflow_store
    grid = {"loss": ["mae", "mse", "steeringloss", "steeringloss2"], "seed": [0, 1, 2]}
    fill_store(uri, "table1", grid, metrics, artifact_root=tmp_path / "artifacts")
    rep = make_report(ComposedExperiment("table1"), uri, tmp_path / "report", summary_run=False)
    page = tmp_path / "report" / "report.html"
    proc = subprocess.run(
        [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom", page.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    ids = rep.dom_ids()
    for table in ids["tables"]:
        assert f'id="{table}"' in dom
    for rows in ids["rows"].values():
        for row in rows:
            assert re.search(rf'<tr[^>]*id="{re.escape(row)}"', dom), row
    for row in ("MAE", "MSE", "SteeringLoss", "SteeringLoss2"):
        assert f">{row}<" in dom
    images = re.findall(r"<img[^>]*>", dom)
    assert len(images) == len(ids["images"]) >= 2
    assert all('src="data:image/png;base64,' in img for img in images)
