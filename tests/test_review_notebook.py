"""notebooks/review.ipynb executes top to bottom (nbclient, a real Jupyter kernel) against a
tiny experiment in an MLflow store, and shows the table, the figures and the drill-down."""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from helpers.report_store import fill_store
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "review.ipynb"


def metrics(run: dict) -> dict[str, float]:
    acc5 = 0.62 + 0.04 * run["row_index"] + 0.01 * run["seed"]
    m = {f"test/acc@{t}": acc5 - 0.1 * (5 - t) for t in range(1, 6)}
    m |= {"test/sd": 6.0 + run["row_index"], "test/mae": 4.0, "test/rmse": 6.0}
    m |= {"test/acc@5_y0-5": 0.9, "test/acc@5_y5-20": 0.5, "test/acc@5_y20-inf": 0.1}
    m |= {"val/acc@5": acc5, "baseline_zero/test/acc@5": 0.677, "baseline_zero/test/sd": 0.0}
    return m


@pytest.mark.slow
def test_review_notebook_executes_on_a_tiny_experiment(tmp_path, monkeypatch, mlflow_store):
    uri = mlflow_store
    grid = {"loss": ["mae", "mse", "steeringloss", "steeringloss2"], "seed": [0, 1, 2]}
    fill_store(uri, "table1", grid, metrics, artifact_root=tmp_path / "artifacts")
    monkeypatch.setenv("STEERLAB_TRACKING_URI", uri)
    monkeypatch.setenv("STEERLAB_EXPERIMENT", "table1")
    monkeypatch.setenv("STEERLAB_REVIEW_OUT", str(tmp_path / "review"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(
        nb,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK.parent)}},
    ).execute()
    outputs = {
        i: "".join(
            o.get("text", "") + "".join(str(v) for v in o.get("data", {}).values())
            for o in c.get("outputs", [])
        )
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code"
    }
    text = "\n".join(outputs.values())
    for row in ("MAE", "MSE", "SteeringLoss", "SteeringLoss2"):
        assert f"| {row} |" in text
    assert "image/png" in str([o for c in nb.cells for o in c.get("outputs", [])])
    assert "test frames, acc@5" in text  # the drill-down ran on a real run's predictions
    assert (tmp_path / "review" / "table1" / "report.html").is_file()
