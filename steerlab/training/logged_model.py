"""A training run's tested network as an MLflow model (``log_model: true``, the default): a
pyfunc (``steerlab.inference.pyfunc``) that takes raw camera frames, with a signature and an
input example of that raw form, the frame contract in its metadata, linked to the run and to
its test metrics; ``register_as=NAME`` also registers it as a new version of the registered
model ``NAME``.

    model = mlflow.pyfunc.load_model("models:/NAME/1")
    camera = np.array([fx, fy, cx, cy, width, height])  # raw pixels; orientation nets only
    degrees = model.predict({"frames": raw_rgb_frames_nhwc_uint8, "camera": camera})
"""

from __future__ import annotations

import json
import logging
import tempfile
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import mlflow
import numpy as np
import torch
from mlflow.models import Model, ModelSignature
from mlflow.types import Schema, TensorSpec

import steerlab
from steerlab.compat.internals import logger_tracking_uri, tracking_uri_for
from steerlab.data.frame_contract import FrameContract
from steerlab.inference import pyfunc
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import save_steering_checkpoint
from steerlab.runs.contract import LOGGED_MODEL_NAME, TAG_LOGGED_MODEL_ID, mlflow_metric_name

log = logging.getLogger("steerlab.train")
#: the file MLflow runs to load the model (``mlflow.models.set_model``)
MODEL_CODE = Path(pyfunc.__file__).with_name("pyfunc_model_code.py")


@dataclass(frozen=True)
class LoggedSteeringModel:
    """What ``log_steering_model`` logged."""

    model_id: str
    model_uri: str  # ``models:/<model_id>``
    registered_name: str | None = None
    registered_version: str | None = None

    @property
    def registry_uri(self) -> str | None:
        """``models:/NAME/VERSION`` when registered."""
        if self.registered_name is None:
            return None
        return f"models:/{self.registered_name}/{self.registered_version}"


def model_signature(net: SteeringNet, contract: FrameContract) -> ModelSignature:
    """The pyfunc's signature: ``frames`` (N, H, W, 3) uint8 raw camera frames at the contract's
    ``raw_size`` (-1 where it is unknown) and, for a network fed orientation maps or any
    ``camera=canonical`` network, ``camera``
    (6,) float64; out (N,) float64 degrees."""
    width, height = contract.raw_size or (-1, -1)
    specs = [TensorSpec(np.dtype(np.uint8), (-1, height, width, 3), pyfunc.FRAMES)]
    if pyfunc.needs_camera(net, contract):
        fields = pyfunc.camera_fields(contract)
        specs.append(TensorSpec(np.dtype(np.float64), (len(fields),), pyfunc.CAMERA))
    if net.speed_input:
        specs.append(TensorSpec(np.dtype(np.float64), (-1,), pyfunc.SPEED))
    out = Schema([TensorSpec(np.dtype(np.float64), (-1,), "steering_deg")])
    return ModelSignature(inputs=Schema(specs), outputs=out)


def model_metadata(net: SteeringNet, contract: FrameContract) -> dict[str, Any]:
    """The model's MLflow metadata: what a raw frame is, what the model does to it, units, the
    network."""
    raw = contract.raw_size
    size = "H, W" if raw is None else f"{raw[1]}, {raw[0]}"
    camera = f"; {pyfunc.CAMERA}: {', '.join(pyfunc.camera_fields(contract))} of the raw camera"
    return {
        "steerlab_version": steerlab.__version__,
        "input": (
            f"{pyfunc.FRAMES}: (N, {size}, 3) uint8 {contract.color}, raw camera frames of one "
            "recording in time order; the model applies 'preprocess' (the frame contract: crop "
            f"{contract.crop_text()}, resize to {contract.width}x{contract.height}); LSTM state "
            "carried from zero"
            + (camera if pyfunc.needs_camera(net, contract) else "")
            + (f"; {pyfunc.SPEED}: (N,) m/s, the speed at each frame" if net.speed_input else "")
        ),
        "output": "steering-wheel angle per frame, degrees",
        "fusion": net.encoder.fusion,
        # JSON-safe: MLflow writes the metadata into the MLmodel YAML
        "preprocess": json.loads(json.dumps(contract.to_dict(), default=str)),
    }


def pip_requirements() -> list[str]:
    """What the model needs installed (given, not inferred: inference would load the model
    in a subprocess). steerlab itself must be importable where the model is loaded."""
    return [
        f"steerlab=={steerlab.__version__}",
        f"torch=={torch.__version__.split('+')[0]}",
        f"mlflow=={mlflow.__version__}",
        f"numpy=={np.__version__}",
        *_opencv_pin(),
    ]


def _opencv_pin() -> list[str]:
    try:
        return [f"opencv-python-headless=={version('opencv-python-headless')}"]
    except PackageNotFoundError:  # another OpenCV build: not pinned
        return []


def log_steering_model(
    tracking_uri: str,
    run_id: str,
    net: SteeringNet,
    net_kwargs: dict,
    contract: FrameContract,
    example_frames: np.ndarray,
    example_camera: np.ndarray | None = None,
    register_as: str | None = None,
    metrics_step: int = 0,
    example_speed: np.ndarray | None = None,
) -> LoggedSteeringModel:
    """Log ``net`` (its weights and frame ``contract`` as a steerlab checkpoint) as the pyfunc
    model of the run ``run_id``; the run's metrics logged at ``metrics_step`` (the test
    metrics') are linked to the model. ``example_frames``: a few (N, H, W, 3) uint8 RGB raw
    camera frames (and the raw camera) as the input example. ``register_as``: also register it
    under that name."""
    example: dict[str, np.ndarray] = {pyfunc.FRAMES: np.ascontiguousarray(example_frames)}
    if pyfunc.needs_camera(net, contract):
        example[pyfunc.CAMERA] = np.asarray(example_camera, dtype=np.float64)
    if net.speed_input:
        example[pyfunc.SPEED] = np.asarray(example_speed, dtype=np.float64)
    # MLflow's fluent API (Model.log) pointed at the run's store for the block, then back to
    # what it was, unset included (setting back mlflow.get_tracking_uri() would make MLflow's
    # default store, ./mlruns, that of whatever runs next)
    with tempfile.TemporaryDirectory() as tmp, tracking_uri_for(tracking_uri):
        ckpt = save_steering_checkpoint(net, net_kwargs, contract, Path(tmp) / "model.ckpt")
        # made here, in the run's experiment: Model.log would make it in the fluent API's
        # experiment (Default, artifacts under ./mlruns)
        client = mlflow.MlflowClient(tracking_uri)
        run = client.get_run(run_id)
        model = client.create_logged_model(
            run.info.experiment_id,
            LOGGED_MODEL_NAME,
            source_run_id=run_id,
            params=dict(run.data.params),
            model_type="steering",
        )
        # Model.log: pyfunc.log_model itself only logs into the fluent API's active run
        info = Model.log(
            None,
            mlflow.pyfunc,
            name=LOGGED_MODEL_NAME,
            python_model=str(MODEL_CODE),  # models from code: nothing pickled
            artifacts={"checkpoint": str(ckpt)},
            signature=model_signature(net, contract),
            input_example=example,
            metadata=model_metadata(net, contract),
            pip_requirements=pip_requirements(),
            registered_model_name=register_as,
            run_id=run_id,
            model_id=model.model_id,
            step=metrics_step,
        )
    version = info.registered_model_version
    if register_as:
        log.info("registered model %s version %s (%s)", register_as, version, info.model_uri)
    return LoggedSteeringModel(
        info.model_id,
        info.model_uri,
        register_as or None,
        None if version is None else str(version),
    )


def metric_step(client: Any, run_id: str, metric: str) -> int:
    """The step at which the run logged ``metric`` last (0 if it never did)."""
    history = client.get_metric_history(run_id, mlflow_metric_name(metric))
    return int(history[-1].step) if history else 0


def log_run_model(config, module, dm, mlflow_logger) -> LoggedSteeringModel | None:
    """Log the run's tested network (``module.net``: the best checkpoint's weights once it
    was tested) with the data's frame contract (``dm.contract``) as its MLflow model
    (``log_model``; ``register_as``), its example the first raw frames of the first test
    sequence and its camera; tag the run with the model id and print where it is. ``config``:
    the run's resolved config (``TrainingPlan.config``)."""
    if not config["log_model"] or mlflow_logger is None:
        return None
    frames, intrinsics = dm.raw_example(frames=2)
    camera = None
    if pyfunc.needs_camera(module.net, dm.contract):
        mount = dm.raw_example_mount() if dm.contract.canonical is not None else None
        camera = pyfunc.camera_array(intrinsics, mount)
    client = mlflow_logger.experiment
    logged = log_steering_model(
        logger_tracking_uri(mlflow_logger),
        mlflow_logger.run_id,
        module.net,
        dict(module.hparams.net or {}),
        dm.contract,
        frames,
        camera,
        register_as=config.get("register_as"),
        metrics_step=metric_step(client, mlflow_logger.run_id, "test/acc@5"),
        example_speed=dm.raw_example_speed(frames=2) if module.net.speed_input else None,
    )
    mlflow_logger.set_tags({TAG_LOGGED_MODEL_ID: logged.model_id})
    where = logged.registry_uri or logged.model_uri
    print(f"MLflow model: {where} (mlflow.pyfunc.load_model; docs/reviewing-results.md)")
    return logged
