"""The wheel: built from the sources, installed (not editable) into a fresh virtualenv, it finds
its configs (``steerlab/conf``) and its commands run from an empty folder elsewhere."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what the wheel is built from (a copy: no build/ or egg-info left in the checkout)
SOURCES = ("steerlab", "conf", "hydra_plugins", "setup.py", "pyproject.toml", "README.md")


def run(args: list, cwd: Path, env: dict | None = None, timeout: int = 600):
    proc = subprocess.run(
        [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, f"{args}: {proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc


def build_wheel(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    for name in SOURCES:
        if (ROOT / name).is_dir():
            ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
            shutil.copytree(ROOT / name, src / name, ignore=ignore)
        else:
            shutil.copy2(ROOT / name, src / name)
    dist = tmp_path / "dist"
    pip = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
    run([*pip, "-w", dist, src], tmp_path)
    (wheel,) = dist.glob("steerlab-*.whl")
    return wheel


def fresh_venv(tmp_path: Path) -> tuple[Path, Path]:
    """A new virtualenv whose dependencies are those of the running one: a ``.pth`` line adds
    its site-packages directory (the path only: the ``.pth`` files in it, such as an editable
    install of this checkout, are not read). Returns the new python and its site-packages."""
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", venv], tmp_path)
    python = venv / "bin" / "python"
    site = Path(
        run(
            [python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], tmp_path
        ).stdout.strip()
    )
    (site / "steerlab_test_dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    return python, site


@pytest.mark.slow
def test_the_installed_wheel_runs_the_commands_from_anywhere(tmp_path):
    wheel = build_wheel(tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"steerlab/conf/train.yaml", "steerlab/conf/dataset/sim.yaml"} <= names
    assert "hydra_plugins/steerlab_optuna_sweeper/__init__.py" in names  # hparams_search=
    python, site = fresh_venv(tmp_path)
    run(
        [
            python,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-index",
            "--ignore-installed",
            wheel,
        ],
        tmp_path,
    )

    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "PYTHONPATH")}
    env["STEERLAB_ROOT"] = str(work)
    where = run(
        [
            python,
            "-c",
            "import steerlab as c; print(c.__file__); print(c.CONF_DIR)",
        ],
        work,
        env,
    ).stdout.split()
    assert where == [str(site / "steerlab" / "__init__.py"), str(site / "steerlab" / "conf")]
    # installed (not editable), the sweeper is found by Hydra's own scan of hydra_plugins
    scan = "from hydra.core.plugins import Plugins as P; print(P.instance().class_name_to_class)"
    assert "SteerlabOptunaSweeper" in run([python, "-c", scan], work, env).stdout

    train = run([python.parent / "steerlab-train", "debug=smoke"], work, env)
    assert "all-zeros baseline" in train.stdout
    assert (work / "outputs" / "mlflow.db").is_file()
    smoke_sim = [f"dataset.sim.{k}={v}" for k, v in (("n_train", 3), ("n_val", 1), ("n_test", 1))]
    smoke_sim.append("dataset.sim.frames_per_sequence=40")  # the data debug=smoke generated
    inspect = run([python, "-m", "steerlab.inspect", *smoke_sim], work, env)
    assert "dataset: sim" in inspect.stdout and "train: 3 sequences, 120 frames" in inspect.stdout
    assert sorted(p.name for p in work.iterdir()) == ["outputs"]  # nothing but outputs/
