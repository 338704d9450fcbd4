"""``python -m steerlab.heldout run=DIR``: a finished training run tested and driven through a
camera it never saw.

``run`` is a run folder, or a glob of them (``'outputs/multiruns/2026-12-24_*/*'``: every
finished simulator run it finds; a run evaluated before is skipped unless ``redo=true``). For
each run: its test split rendered again through the held-out camera (``heldout.*``, by default
``experiment=camera_shift``'s) and predicted by its best checkpoint, and its roads driven
through that camera (``heldout.episodes`` per world), beside its own cameras on the same
frames and roads. The metrics go into the run's MLflow run as ``heldout_camera/...``
(``python -m steerlab.report`` shows them as the held-out camera table) and into
``<run folder>/heldout_camera/``. The library is ``steerlab.training.held_out_camera``.
"""

from __future__ import annotations

import glob
import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from steerlab.cli.scaffold import command
from steerlab.display.numbers import number, percent
from steerlab.display.text_table import text_table
from steerlab.errors import DataError
from steerlab.runs.contract import drive_metric_name, held_out_metric_name, mlflow_metric_name
from steerlab.runs.resume import RUN_STATE
from steerlab.training.held_out_camera import (
    HeldOutCameraOptions,
    TrainedRun,
    evaluate_held_out_camera,
)

log = logging.getLogger("steerlab.heldout")

#: the table's columns: (header, metric, own-camera metric, percent)
COLUMNS = (
    ("test acc@5", "test/acc@5", "test/acc@5", True),
    ("test MAE (deg)", "test/mae", "test/mae", False),
    ("mean |bias| (deg)", "test/bias_abs_mean_deg", "test/bias_abs_mean_deg", False),
    ("autonomy", drive_metric_name("autonomy"), None, True),
    ("interventions/km", drive_metric_name("interventions_per_km"), None, False),
)


def run_folders(pattern: str) -> tuple[list[Path], bool]:
    """The run folders ``pattern`` names (a folder, or a glob: those of its matches that are
    run folders) and whether it was a glob; a ``DataError`` when it names none."""
    path = Path(pattern).expanduser()
    if path.is_dir():
        return [path], False
    found = sorted(Path(p) for p in glob.glob(str(path)) if (Path(p) / RUN_STATE).is_file())
    if not found:
        raise DataError(f"run={pattern}: no training run folder (a folder with {RUN_STATE}) there")
    return found, True


def own_metrics(run: TrainedRun, names: list[str]) -> dict[str, float]:
    """The run's own values of ``names`` (steerlab names), from its MLflow run."""
    if not run.mlflow_run_id:
        return {}
    from mlflow import MlflowClient

    stored = MlflowClient(run.tracking_uri).get_run(run.mlflow_run_id).data.metrics
    return {n: stored[mlflow_metric_name(n)] for n in names if mlflow_metric_name(n) in stored}


def table_rows(run: TrainedRun, metrics: dict[str, float]) -> list[list[str]]:
    """Two lines of the table for ``run``: its own cameras, the held-out camera."""
    own = own_metrics(run, [c[2] for c in COLUMNS if c[2]])
    lines = []
    for label, own_camera in (("own cameras", True), ("held-out camera", False)):
        cells = [run.name, label]
        for _, metric, own_name, pct in COLUMNS:
            if own_camera:
                value = own.get(own_name) if own_name else None
                value = metrics.get(held_out_metric_name(metric, True), value)
            else:
                value = metrics.get(held_out_metric_name(metric))
            cells.append(percent(value) if pct else number(value))
        lines.append(cells)
    return lines


@command("heldout")
def main(cfg: DictConfig) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    opts = HeldOutCameraOptions(**OmegaConf.to_container(cfg.heldout, resolve=True))
    folders, many = run_folders(str(cfg.run))
    rows = []
    for folder in folders:
        try:
            run = TrainedRun.from_folder(folder)
        except DataError as exc:
            if not many:
                raise
            log.info("skipped: %s", exc)
            continue
        done = run.result()
        if done is not None and not cfg.redo:
            log.info("%s: evaluated before (redo=true evaluates it again)", run.name)
            metrics = done["metrics"]
        else:
            log.info("%s: through %s", run.name, opts.describe())
            metrics = evaluate_held_out_camera(run, opts, log_mlflow=bool(cfg.mlflow))
        rows += table_rows(run, metrics)
    headers = ["run", "camera", *(c[0] for c in COLUMNS)]
    print(text_table(headers, rows))
    print(
        "own cameras: the run's test split and its drive of the same roads (the first "
        f"{opts.episodes or 'all'} per world); held-out camera: {opts.describe()}"
    )


if __name__ == "__main__":
    main()
