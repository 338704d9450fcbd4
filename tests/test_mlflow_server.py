"""A real ``mlflow server`` over a steerlab-style SQLite store, queried through its REST API."""

from __future__ import annotations

import json
import os
import shutil
import sys
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

import mlflow
import pytest
from helpers.local_server import free_port, local_server

SERVER_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "mlflow_server.sh"
#: seconds to wait for /health: the server took 18 s to start here (2 busy CPU cores)
START_TIMEOUT_S = 120
RUNS = [  # loss, fusion, seed, test/acc_at_5, test/sd
    ("mae", "none", 0, 0.61, 3.5),
    ("steeringloss2", "none", 0, 0.72, 4.25),
    ("steeringloss2", "input", 1, 0.75, 4.5),
]


def _fill_store(db: Path) -> dict[str, tuple]:
    client = mlflow.MlflowClient(f"sqlite:///{db}")
    exp_id = client.create_experiment("table1", artifact_location=(db.parent / "arts").as_uri())
    client.create_experiment("table2")  # another experiment, whose runs must not show up
    runs = {}
    for loss, fusion, seed, acc, sd in RUNS:
        tags = {"loss": loss, "fusion": fusion, "seed": str(seed)}
        run = client.create_run(exp_id, tags=tags, run_name=f"sim-{loss}-{fusion}-s{seed}")
        client.log_param(run.info.run_id, "loss/name", loss)
        client.log_metric(run.info.run_id, "test/acc_at_5", acc)
        client.log_metric(run.info.run_id, "test/sd", sd)
        client.set_terminated(run.info.run_id)
        runs[run.info.run_id] = (loss, fusion, seed, acc, sd)
    return runs


def _mlflow_command() -> list[str]:
    exe = Path(sys.executable).with_name("mlflow")
    return [str(exe)] if exe.exists() else [shutil.which("mlflow") or "mlflow"]


def _get(url: str, timeout: float = 10) -> tuple[int, bytes]:
    with urllib.request.urlopen(url, timeout=timeout) as resp:
        return resp.status, resp.read()


def _api(base: str, endpoint: str, body: dict | None = None, **query: str) -> dict:
    url = f"{base}/api/2.0/mlflow/{endpoint}"
    if query:
        url += "?" + urllib.parse.urlencode(query)
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as resp:
        return json.loads(resp.read())


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """``(base_url, runs, artifacts)``: ``scripts/mlflow_server.sh`` on a free port over a
    filled store (bound to 127.0.0.1, the script's default)."""
    tmp_path = tmp_path_factory.mktemp("mlflow_server")
    db = tmp_path / "mlflow.db"
    runs = _fill_store(db)
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    env.update(MLFLOW=_mlflow_command()[0], PORT=str(port), WORKERS="1")  # HOST: the default
    with local_server(
        [str(SERVER_SCRIPT), f"sqlite:///{db}", str(tmp_path / "arts")],
        f"{base}/health",
        tmp_path / "server.log",
        START_TIMEOUT_S,
        env=env,
        cwd=tmp_path,
    ):
        yield base, runs, tmp_path / "arts"


@pytest.mark.slow
def test_runs_found_through_the_rest_api(server):
    base, runs, _ = server
    exp = _api(base, "experiments/get-by-name", experiment_name="table1")["experiment"]
    found = _api(
        base,
        "runs/search",
        {"experiment_ids": [exp["experiment_id"]], "max_results": 100},
    )["runs"]
    assert {r["info"]["run_id"] for r in found} == set(runs)
    for r in found:
        loss, fusion, seed, acc, sd = runs[r["info"]["run_id"]]
        assert r["info"]["status"] == "FINISHED"
        tags = {t["key"]: t["value"] for t in r["data"]["tags"]}
        assert (tags["loss"], tags["fusion"], tags["seed"]) == (loss, fusion, str(seed))
        params = {p["key"]: p["value"] for p in r["data"]["params"]}
        assert params == {"loss/name": loss}
        metrics = {m["key"]: m["value"] for m in r["data"]["metrics"]}
        assert metrics == pytest.approx({"test/acc_at_5": acc, "test/sd": sd})

    # the search language through the same API: one loss, best accuracy first
    best = _api(
        base,
        "runs/search",
        {
            "experiment_ids": [exp["experiment_id"]],
            "filter": "tags.loss = 'steeringloss2' and metrics.`test/acc_at_5` > 0.7",
            "order_by": ["metrics.`test/acc_at_5` DESC"],
        },
    )["runs"]
    assert [runs[r["info"]["run_id"]][1] for r in best] == ["input", "none"]


@pytest.mark.slow
def test_unknown_experiment_is_a_404(server):
    base, _, _ = server
    with pytest.raises(urllib.error.HTTPError) as err:
        _api(base, "experiments/get-by-name", experiment_name="table9")
    assert err.value.code == 404
    assert json.loads(err.value.read())["error_code"] == "RESOURCE_DOES_NOT_EXIST"


@pytest.mark.slow
def test_training_logs_through_the_server_and_uploads_artifacts(server, tmp_path, sim_root):
    """What a cluster does: ``MLFLOW_TRACKING_URI`` names the server; the run and its artifacts
    end up in the server's store, none in the job's own outputs/."""
    from helpers.commands import run_command

    base, _, artifacts = server
    run = run_command(
        "train",
        tmp_path,
        "debug=smoke",
        f"dataset.root={sim_root}",
        timeout=600,
        env={"MLFLOW_TRACKING_URI": base},
    )
    assert run.returncode == 0, run.stderr[-3000:]
    client = mlflow.MlflowClient(base)
    (r,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    assert r.info.status == "FINISHED" and "test/acc_at_5" in r.data.metrics
    assert r.info.artifact_uri.startswith("mlflow-artifacts:")  # proxied by the server
    listed = {a.path for a in client.list_artifacts(r.info.run_id, "predictions")}
    assert "predictions/predictions_test.csv" in listed
    assert list(artifacts.rglob("predictions_test.csv"))  # stored where the server keeps them
    assert not (tmp_path / "outputs" / "mlflow.db").exists()
    assert not (tmp_path / "outputs" / "mlartifacts").exists()


def test_docs_and_scripts_bind_mlflow_to_localhost():
    """Every ``mlflow ui``/``mlflow server`` command shown to users binds to 127.0.0.1 unless
    the user asks for another address."""
    import re

    root = Path(__file__).resolve().parents[1]
    files = [root / "README.md", *root.glob("docs/*.md"), *root.glob("scripts/*")]
    files += [*root.glob("benchmarks/*.md"), *root.glob("notebooks/*.ipynb")]
    command = re.compile(r"mlflow (?:ui|server)\b[^`]*--backend-store-uri[^`]*")
    found = 0
    for path in files:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            for cmd in command.findall(line):
                found += 1
                assert "--host 127.0.0.1" in cmd, f"{path}:{n}: {cmd}"
            for host in re.findall(r"--host\s+([^\s`]+)", line):  # any other bind address
                assert host in ("127.0.0.1", '"${HOST:-127.0.0.1}"'), f"{path}:{n}: {line}"
    assert found >= 2  # the mlflow ui commands of the README and docs/
    script = (root / "scripts" / "mlflow_server.sh").read_text()
    assert '--host "${HOST:-127.0.0.1}"' in script
