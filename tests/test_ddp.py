"""Distributed data parallel training (``trainer=ddp``) with 2 CPU processes (gloo): one MLflow
run, and evaluation metrics and predictions equal to one process evaluating the same weights."""

from __future__ import annotations

import csv
from pathlib import Path

import lightning as L
import mlflow
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from steerlab import CONF_DIR
from steerlab.data.datamodule import PADDING, ShardedEvalSampler, interleave_shards
from steerlab.runs.contract import mlflow_metric_name
from steerlab.training.builders import build_datamodule, build_source
from steerlab.training.module import SteeringModule


class _Items(torch.utils.data.Dataset):
    def __init__(self, n: int):
        self.n = n

    def __len__(self) -> int:
        return self.n


@pytest.mark.parametrize(("n", "world"), [(5, 2), (1, 2), (4, 2), (7, 3), (0, 2)])
def test_sharded_eval_sampler_covers_every_item_once_with_equal_step_counts(n, world):
    shares = [list(ShardedEvalSampler(_Items(n), num_replicas=world, rank=r)) for r in range(world)]
    assert len({len(s) for s in shares}) == 1  # every process runs the same number of steps
    real = [[i for i in s if i != PADDING] for s in shares]
    assert sorted(i for s in real for i in s) == list(range(n))
    assert interleave_shards(real) == list(range(n))


def _read_predictions(path: Path) -> list[tuple[str, int, float]]:
    with path.open() as f:
        return [
            (r["sequence"], int(r["frame"]), float(r["prediction_deg"])) for r in csv.DictReader(f)
        ]


@pytest.mark.slow
def test_two_process_ddp_logs_one_run_with_the_single_process_metrics(tmp_path, sim_root):
    from helpers.commands import run_command

    # 2 validation and 3 test sequences: both processes evaluate some, one of them pads
    overrides = [
        "debug=smoke",
        f"dataset.root={sim_root}",
        "fusion=conv3",
        "dataset.sim.n_val=2",
        "dataset.sim.n_test=3",
    ]
    run = run_command(
        "train",
        tmp_path,
        *overrides,
        "trainer=ddp",
        "trainer.accelerator=cpu",
        "trainer.devices=2",
        "compute.threads=1",
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    (mlrun,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    assert mlrun.info.status == "FINISHED"
    assert mlrun.data.params["trainer/strategy"] == "ddp"
    assert mlrun.data.params["trainer/devices"] == "2"
    out_dir = Path(mlrun.data.tags["output_dir"])
    # one best and one last checkpoint, whatever the number of processes
    assert sorted(p.name for p in (out_dir / "checkpoints").iterdir()) == ["best.ckpt", "last.ckpt"]

    # one process evaluates the same weights on the same data
    GlobalHydra.instance().clear()
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"paths.root_dir={tmp_path}"])
    # the nodes the datamodule reads, resolved (``paths.output_dir`` needs a Hydra run)
    nodes = ("dataset", "data", "fusion", "model", "camera")
    config = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in nodes}
    config["paths"] = {"cache_dir": cfg.paths.cache_dir}
    dm = build_datamodule(config, build_source(config))
    best = mlrun.data.tags["best_checkpoint"]
    module = SteeringModule.load_from_checkpoint(best, weights_only=True)
    trainer = L.Trainer(
        accelerator="cpu",
        devices=1,
        precision=mlrun.data.tags["precision"],
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    single = {}
    for run_eval in (trainer.validate, trainer.test):
        run_eval(module, datamodule=dm, verbose=False)
        single.update({k: float(v) for k, v in trainer.callback_metrics.items()})
    keys = [k for k in single if k.startswith(("val/", "test/"))]
    assert {"val/acc@5", "val/sd", "val/loss", "test/acc@5", "test/mae", "test/rmse"} <= set(keys)
    logged = {k: mlrun.data.metrics[mlflow_metric_name(k)] for k in keys}
    for k in ("val/acc@5", "val/loss", "test/acc@5", "test/sd", "test/mae"):
        print(f"{k}: 2 processes {logged[k]!r}, 1 process {single[k]!r}")
    assert logged == pytest.approx({k: single[k] for k in keys}, rel=1e-5, abs=1e-6, nan_ok=True)

    # the predictions of both processes, each frame once, in the data set's order
    ddp_rows = _read_predictions(out_dir / "predictions_test.csv")
    seqs = {dm.cache.sequences[s].name for s in dm.split_ids("test")}
    n_test = sum(dm.cache.sequences[s].length for s in dm.split_ids("test"))
    assert len(ddp_rows) == n_test == len({(s, f) for s, f, _ in ddp_rows})
    assert {s for s, _, _ in ddp_rows} == seqs
    single_rows = [
        (dm.cache.sequences[s].name, int(f), float(p))
        for s, frames, _, preds in module.predictions["test"]
        for f, p in zip(frames, preds, strict=True)
    ]
    assert [r[:2] for r in ddp_rows] == [r[:2] for r in single_rows]
    assert [r[2] for r in ddp_rows] == pytest.approx([r[2] for r in single_rows], abs=1e-3)
