"""How steerlab's metric names are stored in MLflow (a light module: no Lightning, no torch).

MLflow metric names may not contain '@', so ``val/acc@5`` is stored as ``val/acc_at_5``.
"""

from __future__ import annotations

import re


def mlflow_metric_name(name: str) -> str:
    """The name under which steerlab stores a metric in MLflow (``acc@5`` -> ``acc_at_5``)."""
    return re.sub(r"[^A-Za-z0-9_/. :-]", "_", name.replace("@", "_at_"))
