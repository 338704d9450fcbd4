"""The quickstart notebook's code runs as written (cells executed in order, without Jupyter)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import matplotlib
import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "quickstart.ipynb"


@pytest.mark.slow
def test_quickstart_notebook_runs(tmp_path, monkeypatch):
    matplotlib.use("Agg")
    work = tmp_path / "notebooks"
    work.mkdir()
    monkeypatch.chdir(work)  # the notebook writes under ../outputs/notebook
    cells = json.loads(NOTEBOOK.read_text())["cells"]
    code = "\n\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
    namespace: dict = {}
    exec(compile(code, str(NOTEBOOK), "exec"), namespace)
    assert namespace["trainer"].state.finished
    assert os.path.isdir(tmp_path / "outputs" / "notebook" / "cache")
