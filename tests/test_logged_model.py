"""MLflow as its users know it, after ``python -m steerlab.train debug=smoke``: the experiment
is marked as model training, each split is a data set input with a digest from the frame
cache's key, and the tested network is a logged pyfunc model on the run that, registered,
loads from ``models:/NAME/1`` and serves: given the raw camera frames of a recording, it
predicts what ``steerlab.predict`` predicts for that recording."""

from __future__ import annotations

import csv
import json
import os
import sys
import urllib.error
import urllib.request

import mlflow
import numpy as np
import pytest
import yaml
from helpers.commands import one_error_line, run_command
from helpers.local_server import free_port, local_server
from mlflow.tracking._tracking_service.utils import _use_tracking_uri

from steerlab.data.camera import Intrinsics
from steerlab.data.frame_contract import FrameContract
from steerlab.data.sequence import SPLITS
from steerlab.errors import DataError
from steerlab.inference.frame_sources import open_source
from steerlab.inference.pyfunc import (
    MAX_REQUEST_FRAMES,
    camera_array,
    camera_intrinsics,
    prepared_frames_prediction,
    raw_frames_prediction,
)
from steerlab.inference.streaming import StreamingStep
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.runs.contract import (
    EXPERIMENT_KIND,
    LOGGED_MODEL_NAME,
    TAG_EXPERIMENT_KIND,
    TAG_LOGGED_MODEL_ID,
)
from steerlab.runs.datasets import split_digest

NAME = "steer_smoke"
TOLERANCE_DEG = 1e-4
#: seconds for ``mlflow models serve`` to answer /ping
SERVE_START_TIMEOUT_S = 120


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One smoke run fed orientation maps after conv3 (camera=native), registered as ``NAME``."""
    root = tmp_path_factory.mktemp("logged_model")
    run = run_command(
        "train",
        root,
        "debug=smoke",
        "fusion=conv3",
        "camera=native",  # the camera's own frames (tests/test_canonical_pipeline.py: canonical)
        f"register_as={NAME}",
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    uri = f"sqlite:///{root}/outputs/mlflow.db"
    client = mlflow.MlflowClient(uri)
    exp = client.get_experiment_by_name("train")
    (train_run,) = client.search_runs([exp.experiment_id])
    return {"root": root, "uri": uri, "client": client, "exp": exp, "run": train_run, "out": run}


def test_the_run_has_its_data_sets_its_model_and_a_training_experiment(trained):
    client, run = trained["client"], trained["run"]
    assert trained["exp"].tags[TAG_EXPERIMENT_KIND] == EXPERIMENT_KIND
    inputs = {[t.value for t in d.tags][0]: d.dataset for d in run.inputs.dataset_inputs}
    assert sorted(inputs) == sorted(SPLITS)
    (cache,) = (trained["root"] / "outputs" / "cache").glob("[0-9a-f]*/")
    (data,) = (trained["root"] / "outputs" / "data" / "sim").glob("*/")
    for split, ds in inputs.items():
        assert ds.name == "sim"
        assert ds.digest == split_digest(cache.name, split)
        assert json.loads(ds.source)["uri"] == str(data)
        profile = json.loads(ds.profile)
        n_seq = len(list((data / split).glob("seq_*")))
        assert profile["sequences"] == n_seq >= 1
        assert profile["frames"] == profile["labelled_frames"] == 40 * n_seq  # smoke: 40 each
    (output,) = run.outputs.model_outputs
    assert run.data.tags[TAG_LOGGED_MODEL_ID] == output.model_id
    model = client.get_logged_model(output.model_id)
    assert model.name == LOGGED_MODEL_NAME and model.source_run_id == run.info.run_id
    assert model.experiment_id == run.info.experiment_id  # in the run's Models tab
    assert not list(trained["root"].rglob("mlruns"))  # nothing in MLflow's default store
    linked = {m.key: m.value for m in model.metrics}
    assert linked["test/acc_at_5"] == pytest.approx(run.data.metrics["test/acc_at_5"])
    assert f"MLflow model: models:/{NAME}/1" in trained["out"].stdout


def test_model_signature_example_and_preprocessing(trained):
    """The signature and the input example show the raw form: camera frames at the training
    frames' size; the metadata holds the checkpoint's frame contract."""
    uri = f"models:/{NAME}/1"
    with _use_tracking_uri(trained["uri"]):  # MLflow's fluent API, then back
        info = mlflow.models.get_model_info(uri)
        local = mlflow.artifacts.download_artifacts(uri, dst_path=str(trained["root"] / "m"))
    inputs = {s.name: s for s in info.signature.inputs.inputs}
    assert sorted(inputs) == ["camera", "frames"]
    assert inputs["frames"].shape == (-1, 160, 320, 3) and inputs["frames"].type == np.uint8
    assert inputs["camera"].shape == (6,)
    stored = info.metadata["preprocess"]
    _, contract = load_steering_checkpoint(trained["run"].data.tags["best_checkpoint"])
    assert stored == json.loads(json.dumps(contract.to_dict()))  # the checkpoint's, unchanged
    assert stored["raw_size"] == [320, 160] and stored["color"] == "RGB"
    assert stored["crop"] == {"top": 56, "bottom": 128, "left": 0, "right": 320}
    assert info.metadata["fusion"] == "conv3" and "degrees" in info.metadata["output"]
    assert "raw camera frames" in info.metadata["input"]
    example = mlflow.models.Model.load(local).load_input_example(local)
    assert example["frames"].shape == (2, 160, 320, 3) and example["frames"].dtype == np.uint8
    assert example["camera"].shape == (6,) and example["camera"][4:].tolist() == [320, 160]


def recording(trained):
    """The smoke test sequence: its raw RGB frames as ``steerlab.predict`` reads them (the
    image folder source), its calibration, and what ``steerlab.predict`` predicts for it."""
    root = trained["root"]
    (seq,) = (root / "outputs" / "data" / "sim").glob("*/test/seq_0000")
    ckpt = trained["run"].data.tags["best_checkpoint"]
    run = run_command(
        "predict",
        root / "predict",
        f"ckpt={ckpt}",
        f"source={seq / 'images'}",
        f"calibration={seq / 'calibration.yaml'}",
        "overlay=false",
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    (folder,) = (root / "predict" / "outputs" / "predict").glob("*/")
    with open(folder / "predictions.csv") as f:
        expected = np.array([float(r["steering_deg"]) for r in csv.DictReader(f)])
    cal = yaml.safe_load((seq / "calibration.yaml").read_text())
    camera = np.array([cal[k] for k in ("fx", "fy", "cx", "cy", "width", "height")], float)
    frames = np.stack([rgb for _, _, rgb in open_source(seq / "images")])
    return frames, camera, expected


def test_registered_model_takes_raw_frames_and_predicts_what_predict_does(trained):
    frames, camera, expected = recording(trained)
    assert len(frames) == len(expected) == 40 and frames.shape[1:] == (160, 320, 3)
    with _use_tracking_uri(trained["uri"]):  # MLflow's fluent API, then back
        model = mlflow.pyfunc.load_model(f"models:/{NAME}/1")
    got = np.asarray(model.predict({"frames": frames, "camera": camera}))
    np.testing.assert_allclose(got, expected, atol=TOLERANCE_DEG, rtol=0)
    trained["recording"] = (frames, camera, expected)


def test_prepared_frames_give_the_same_degrees_from_python(trained):
    """The already-prepared form (the network's own input), from Python: the same degrees."""
    frames, camera, expected = trained.get("recording") or recording(trained)
    net, contract = load_steering_checkpoint(trained["run"].data.tags["best_checkpoint"])
    step = StreamingStep(net, contract)
    prepared = np.stack([step.network_input(f)[0].numpy().transpose(1, 2, 0) for f in frames])
    got = prepared_frames_prediction(net, contract, prepared, camera)
    np.testing.assert_allclose(got, expected, atol=TOLERANCE_DEG, rtol=0)


def test_camera_array_and_intrinsics_round_trip():
    raw = Intrinsics(250.0, 240.0, 161.5, 77.0, 320, 160)
    assert camera_intrinsics(camera_array(raw)) == raw


def test_bad_model_inputs_are_named(trained):
    net, contract = load_steering_checkpoint(trained["run"].data.tags["best_checkpoint"])
    raw = np.zeros((2, 160, 320, 3), np.uint8)
    with pytest.raises(DataError, match=r"frames: expected \(N, 160, 320, 3\) uint8 RGB raw"):
        raw_frames_prediction(net, contract, raw[:, :60])
    with pytest.raises(DataError, match="expected uint8"):
        raw_frames_prediction(net, contract, raw.astype(np.float32))
    with pytest.raises(DataError, match="give 'camera'"):
        raw_frames_prediction(net, contract, raw)
    prepared = np.zeros((2, 66, 200, 3), np.uint8)
    with pytest.raises(DataError, match=r"frames: expected \(N, 66, 200, 3\)"):
        prepared_frames_prediction(net, contract, prepared[:, :60])
    assert isinstance(contract, FrameContract)


def test_register_as_is_checked(tmp_path):
    run = run_command("train", tmp_path, "register_as=a/b", timeout=120)
    assert "registered model name" in one_error_line(run, "register_as='a/b'")


@pytest.mark.slow
def test_served_model_given_raw_frames_returns_what_predict_returns(trained):
    """``mlflow models serve`` on the logged model, given the raw frames of a recording (as
    the camera records them), returns what ``steerlab.predict`` returns for it (1e-4 deg)."""
    frames, camera, expected = trained.get("recording") or recording(trained)
    assert frames.shape == (40, 160, 320, 3)  # raw: neither cropped nor resized
    url = f"http://127.0.0.1:{free_port()}"
    env = {**os.environ, "MLFLOW_TRACKING_URI": trained["uri"]}
    with local_server(
        [sys.executable, "-m", "mlflow", "models", "serve", "-m", f"models:/{NAME}/1",
         "--env-manager", "local", "-h", "127.0.0.1", "-p", url.rsplit(":", 1)[1]],
        f"{url}/ping",
        trained["root"] / "serve.log",
        SERVE_START_TIMEOUT_S,
        env=env,
    ):  # fmt: skip
        body = json.dumps({"inputs": {"frames": frames.tolist(), "camera": camera.tolist()}})
        request = urllib.request.Request(
            f"{url}/invocations", body.encode(), {"Content-Type": "application/json"}
        )
        with urllib.request.urlopen(request, timeout=120) as response:
            answer = json.loads(response.read())
        # a bad camera and a batch over the limit: one JSON message each, no traceback
        nan_camera = [float("nan"), *camera.tolist()[1:]]
        bad = _post_error(url, {"frames": frames[:2].tolist(), "camera": nan_camera})
        assert bad[0] == 400 and "finite" in bad[1]["message"]
        many = np.repeat(frames[:1], MAX_REQUEST_FRAMES + 1, axis=0)
        big = _post_error(url, {"frames": many.tolist(), "camera": camera.tolist()})
        assert big[0] == 413 and f"the limit is {MAX_REQUEST_FRAMES}" in big[1]["message"]
        for _, body in (bad, big):
            assert "stack_trace" not in body and "Traceback" not in json.dumps(body)
    got = np.asarray(answer["predictions"], dtype=float).reshape(-1)
    np.testing.assert_allclose(got, expected, atol=TOLERANCE_DEG, rtol=0)


def _post_error(url: str, inputs: dict) -> tuple[int, dict]:
    """The status and JSON body of a request the served model refuses."""
    body = json.dumps({"inputs": inputs}, allow_nan=True).encode()
    request = urllib.request.Request(
        f"{url}/invocations", body, {"Content-Type": "application/json"}
    )
    try:
        urllib.request.urlopen(request, timeout=120)
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())
    raise AssertionError("the served model accepted a bad request")
