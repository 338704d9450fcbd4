"""A training run's data as MLflow data set inputs: one per split (``train``, ``val``,
``test``), the split as the input's context.

Each input is named by the data set (``sim``, ``livi``, ...), has the data set's root as its
source and a digest derived from the frame cache's key, which names exactly the data the
frames were made from (reader, options, file fingerprint, size, interpolation): two runs on
the same data share the digests, in the UI's Dataset column too. The profile holds the
split's frame and sequence counts (labelled frames apart), the schema what a frame is.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mlflow.data.dataset import Dataset
from mlflow.data.sources import LocalArtifactDatasetSource
from mlflow.entities import DatasetInput, InputTag
from mlflow.utils.mlflow_tags import MLFLOW_DATASET_CONTEXT

from steerlab.compat.internals import dataset_entity

#: the splits a training run logs, in this order
SPLITS = ("train", "val", "test")


def split_digest(cache_key: str, split: str) -> str:
    """The digest of one split of the cache ``cache_key``: 10 hex digits of
    ``sha256("<cache_key>/<split>")`` (MLflow shows up to about 10 characters)."""
    return hashlib.sha256(f"{cache_key}/{split}".encode()).hexdigest()[:10]


@dataclass(frozen=True)
class SplitCounts:
    """What a split holds."""

    sequences: int
    frames: int
    labelled_frames: int

    def profile(self) -> dict[str, int]:
        return {
            "sequences": self.sequences,
            "frames": self.frames,
            "labelled_frames": self.labelled_frames,
        }


class SplitDataset(Dataset):
    """One split of a steering data set as an ``mlflow.data`` data set."""

    def __init__(
        self,
        name: str,
        root: str | Path,
        cache_key: str,
        split: str,
        counts: SplitCounts,
        frame_shape: tuple[int, int, int] = (3, 66, 200),
    ):
        self.split, self.counts, self.frame_shape = split, counts, tuple(frame_shape)
        self.cache_key = cache_key
        source = LocalArtifactDatasetSource(str(Path(root).expanduser().resolve()))
        super().__init__(source=source, name=name, digest=split_digest(cache_key, split))

    def _compute_digest(self) -> str:
        return split_digest(self.cache_key, self.split)

    @property
    def profile(self) -> dict[str, Any]:
        return {"split": self.split, **self.counts.profile(), "cache_key": self.cache_key}

    @property
    def schema(self) -> dict[str, Any]:
        c, h, w = self.frame_shape
        return {
            "frame": {"dtype": "uint8", "shape": [c, h, w], "channels": "RGB"},
            "steering_deg": {"dtype": "float32", "unit": "degrees"},
        }

    def to_dict(self) -> dict[str, str]:
        return {
            **super().to_dict(),
            "profile": json.dumps(self.profile),
            "schema": json.dumps(self.schema),
        }


def dataset_inputs(datasets: list[SplitDataset]) -> list[DatasetInput]:
    """The MLflow inputs of ``datasets``, each with its split as context."""
    return [
        DatasetInput(dataset_entity(d), tags=[InputTag(MLFLOW_DATASET_CONTEXT, d.split)])
        for d in datasets
    ]


def log_dataset_inputs(client: Any, run_id: str, datasets: list[SplitDataset]) -> None:
    """Log ``datasets`` as the inputs of the run ``run_id`` (an ``MlflowClient``'s store)."""
    if datasets:
        client.log_inputs(run_id, datasets=dataset_inputs(datasets))
