"""``python -m steerlab.train dataset=<reader> dataset.root=PATH`` trains and tests on every
reader's layout exactly as on the simulator, and the MLflow run records the data set."""

from __future__ import annotations

from pathlib import Path

import mlflow
import pytest
from helpers.folder_data import make_folder_dataset
from helpers.layouts import (
    write_livi,
    write_pandora,
    write_udacity_evaluation,
    write_udacity_recording,
    write_udacity_sim,
)
from test_train_integration import compose_cfg

from steerlab.cli.training_plan import plan_training
from steerlab.training.run import train

#: a data set that ships no calibration (the field-of-view assumption) trains on its own
#: frames; camera=canonical refuses it (tests/test_canonical_pipeline.py). Pandora's built-in
#: calibration and the folder format's files are warped into the canonical camera.
NO_CALIBRATION = "camera=native"


def livi(root: Path) -> list[str]:
    write_livi(root, {"train": {"1": 16, "2": 14}, "val": {"3": 12}, "test": {"4": 12}})
    return [NO_CALIBRATION]


def pandora(root: Path) -> list[str]:
    write_pandora(root, {"train": {"a": 12, "b": 10}, "val": {"c": 10}, "test": {"d": 9}})
    return []


def udacity(root: Path) -> list[str]:
    for i in range(4):
        write_udacity_recording(root / f"HMB_{i + 1}", 12, seed=i)
    write_udacity_evaluation(root / "Ch2_001", 10)
    return [NO_CALIBRATION]


def udacity_sim(root: Path) -> list[str]:
    write_udacity_sim(root, 60, paths="windows")
    return ["dataset.chunk_frames=12", NO_CALIBRATION]


def folder(root: Path) -> list[str]:
    make_folder_dataset(root, {"train": [14, 12], "val": [10], "test": [10]})
    return []


READERS = {
    "livi": livi,
    "pandora": pandora,
    "udacity": udacity,
    "udacity_sim": udacity_sim,
    "folder": folder,
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(READERS))
def test_smoke_training_on_each_reader(tmp_path, name):
    root = tmp_path / "data"
    extra = READERS[name](root)
    cfg = compose_cfg(
        tmp_path,
        [
            f"dataset={name}",
            f"dataset.root={root}",
            "dataset.progress=false",
            "fusion=input",
            *extra,
        ],
    )
    metrics = train(plan_training(cfg))
    assert 0 <= metrics["val/acc@5"] <= 1
    out = Path(cfg.paths.output_dir)
    test_csv = (out / "predictions_test.csv").read_text().splitlines()
    if name in ("livi", "pandora"):  # their test splits have no labels: predictions only
        assert "test/acc@5" not in metrics
        assert test_csv[1].split(",")[2] == ""
        assert len(test_csv) == 1 + {"livi": 12, "pandora": 9}[name]
    else:
        assert 0 <= metrics["test/acc@5"] <= 1
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    (run,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    assert run.info.status == "FINISHED"
    assert run.data.tags["dataset"] == name
    assert run.data.tags["dataset_root"] == str(root.resolve())
    assert run.data.params["dataset/root"] == str(root)
    assert run.data.metrics["data/dropped_frames"] == 0
