"""MLflow tracking: the default SQLite store, metric names MLflow accepts, artifact helpers.

MLflow metric names may not contain '@', so ``val/acc@5`` is stored as ``val/acc_at_5``
(``mlflow_metric_name``); everywhere else (console, checkpoints, Lightning) the name keeps '@'.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from lightning.pytorch.loggers import MLFlowLogger

DEFAULT_STORE = "outputs/mlflow.db"


def mlflow_metric_name(name: str) -> str:
    """The name under which steerlab stores a metric in MLflow (``acc@5`` -> ``acc_at_5``)."""
    return re.sub(r"[^A-Za-z0-9_/. :-]", "_", name.replace("@", "_at_"))


def resolve_tracking_uri(uri: str | None = None) -> str:
    """``uri``, else ``$MLFLOW_TRACKING_URI``, else the SQLite store under ``outputs/``.

    A relative SQLite path is made absolute, so the store does not depend on the working folder.
    """
    uri = uri or os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{DEFAULT_STORE}"
    prefix = "sqlite:///"
    if uri.startswith(prefix):
        path = uri[len(prefix) :]
        if not path.startswith("/"):
            path = str(Path(path).resolve())
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        uri = prefix + path
    return uri


class SteerlabMLFlowLogger(MLFlowLogger):
    """``MLFlowLogger`` with steerlab's metric-name mapping and a resolved SQLite store."""

    def __init__(self, tracking_uri: str | None = None, **kwargs: Any) -> None:
        artifacts = kwargs.get("artifact_location")
        if artifacts and "://" not in str(artifacts):
            kwargs["artifact_location"] = Path(artifacts).resolve().as_uri()
        super().__init__(tracking_uri=resolve_tracking_uri(tracking_uri), **kwargs)

    def log_metrics(self, metrics: dict[str, float], step: int | None = None) -> None:
        super().log_metrics({mlflow_metric_name(k): v for k, v in metrics.items()}, step)

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        self.experiment.log_artifact(self.run_id, str(path), artifact_path)

    def set_tags(self, tags: dict[str, Any]) -> None:
        for k, v in tags.items():
            self.experiment.set_tag(self.run_id, k, str(v))
