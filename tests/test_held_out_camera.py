"""``python -m steerlab.heldout``: a finished run through a camera it never saw. Its options
and refusals (one line each, in process), the own cameras' drive summed again over the held-out
drive's roads (hand-computed), and the whole command on a smoke run that reads the speed
(slow): the same test roads through another camera, metrics in the run's MLflow run, a second
call skipped."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from helpers.commands import one_error_line, run_command

from steerlab.errors import ConfigError
from steerlab.runs.contract import held_out_metric_name
from steerlab.training.held_out_camera import HeldOutCameraOptions, own_camera_drive

EPISODE_COLUMNS = ["policy", "scenario", "episode", "seed", "km", "interventions", "elapsed_s"]


def _episodes(path: Path, rows: list[tuple]) -> Path:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(EPISODE_COLUMNS)
        w.writerows(rows)
    return path


def test_the_own_cameras_drive_is_summed_over_the_same_first_roads(tmp_path):
    """Autonomy = 1 - interventions x 6 s / elapsed, interventions / km: sums over the model's
    first ``episodes`` roads of each world (the baselines' rows and later roads left out)."""
    path = _episodes(
        tmp_path / "episodes.csv",
        [
            ("m", "rural", 0, 11, 0.5, 1, 60.0),
            ("m", "rural", 1, 12, 0.5, 0, 60.0),
            ("m", "rural", 2, 13, 0.5, 5, 60.0),  # a third road: beyond episodes=2
            ("m", "urban", 0, 21, 0.5, 2, 40.0),
            ("expert", "rural", 0, 11, 0.5, 0, 60.0),
            ("zero", "urban", 0, 21, 0.5, 9, 40.0),
        ],
    )
    got = own_camera_drive(path, 2, ("rural", "urban"))
    assert got["drive/rural/autonomy"] == pytest.approx(1 - 1 * 6 / 120)  # 0.95
    assert got["drive/rural/interventions_per_km"] == pytest.approx(1 / 1.0)
    assert got["drive/urban/autonomy"] == pytest.approx(1 - 2 * 6 / 40)  # 0.70
    assert got["drive/overall/autonomy"] == pytest.approx(1 - 3 * 6 / 160)  # 0.8875
    assert got["drive/overall/interventions_per_km"] == pytest.approx(3 / 1.5)
    assert own_camera_drive(tmp_path / "none.csv", 2, ("rural",)) == {}


@pytest.mark.parametrize(
    ("options", "says"),
    [
        ({"hfov_deg_range": (85.0, 80.0)}, "heldout.hfov_deg_range"),
        ({"hfov_deg_range": (10.0, 80.0)}, "heldout.hfov_deg_range"),
        ({"principal_shift_frac": (0.5, 0.0)}, "heldout.principal_shift_frac"),
        ({"episodes": 0}, "heldout.episodes"),
    ],
)
def test_a_bad_held_out_camera_is_refused_naming_its_key(options, says):
    with pytest.raises(ConfigError, match=says):
        HeldOutCameraOptions(**options)


def test_the_defaults_are_the_camera_shift_experiments_camera():
    opts = HeldOutCameraOptions()
    assert opts.sim_overrides() == {
        "test_hfov_deg_range": [80.0, 85.0],
        "test_principal_shift_frac": [0.08, 0.03],
    }
    assert opts.describe(16) == (
        "hfov 80-85 deg, principal point shifted (0.08, 0.03), 16 roads per world"
    )


def test_the_command_refuses_what_is_not_a_finished_run(cli, tmp_path):
    one_error_line(cli("heldout", f"run={tmp_path}/nowhere"), "run=", "no training run folder")
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "run_state.json").write_text(json.dumps({"status": "running"}))
    one_error_line(cli("heldout", f"run={unfinished}"), "the run is running, not finished")
    line = one_error_line(cli("heldout", f"run={unfinished}", "heldout.episodes=0"))
    assert "heldout.episodes=0" in line


@pytest.mark.slow
def test_a_smoke_run_through_the_held_out_camera(tmp_path):
    """A smoke model that reads the speed (``model.net.speed_input``: trained, tested, its
    MLflow model logged and driven with it), then tested and driven through the held-out
    camera."""
    root = tmp_path / "root"
    proc = run_command(
        "train",
        root,
        "debug=smoke",
        "closed_loop.enabled=true",
        "logger=mlflow",
        "model.net.speed_input=true",
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Closed loop" in proc.stdout and "MLflow model:" in proc.stdout
    (folder,) = (p.parent for p in root.glob("outputs/runs/*/run_state.json"))
    proc = run_command("heldout", root, f"run={folder}", timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "held-out camera" in proc.stdout and "own cameras" in proc.stdout
    result = json.loads((folder / "heldout_camera" / "heldout.json").read_text())
    metrics = result["metrics"]
    for name in ("test/acc@5", "baseline_zero/test/acc@5", "drive/overall/autonomy"):
        assert held_out_metric_name(name) in metrics, sorted(metrics)
    assert held_out_metric_name("drive/overall/autonomy", own_camera=True) in metrics
    # the same test frames and labels, through another camera: raw cx moved, labels equal
    own = _per_sequence(folder / "per_sequence_test.csv")
    held = _per_sequence(folder / "heldout_camera" / "per_sequence_test.csv")
    assert own.keys() == held.keys()
    for name in own:
        assert own[name]["frames"] == held[name]["frames"]
        assert float(held[name]["raw_cx"]) > float(own[name]["raw_cx"])
    # the zero baseline scores the labels alone: the same on both
    from mlflow import MlflowClient

    state = json.loads((folder / "run_state.json").read_text())
    stored = MlflowClient(state["tracking_uri"]).get_run(state["mlflow_run_id"]).data
    assert stored.metrics["heldout_camera/baseline_zero/test/acc_at_5"] == pytest.approx(
        stored.metrics["baseline_zero/test/acc_at_5"]
    )
    assert "80-85 deg" in stored.tags["heldout_camera"]
    again = run_command("heldout", root, f"run={folder}", timeout=300)
    assert again.returncode == 0 and "evaluated before" in again.stderr


def _per_sequence(path: Path) -> dict[str, dict]:
    with path.open(newline="") as f:
        return {r["sequence"]: r for r in csv.DictReader(f)}
