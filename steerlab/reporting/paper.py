"""The paper's data sets and published values: Wan, Song, Lu, "Incorporating Orientations into
End-to-end Driving Model for Steering Control", Tables 1-3."""

from __future__ import annotations

from collections.abc import Iterable

PAPER_DATASETS = ("livi", "pandora")
DATASET_LABELS = {"livi": "LiVi-Set", "pandora": "PandoraDriving"}
#: the paper table's metrics, in the order of a published pair
PAPER_METRICS = ("acc@5", "sd")

_TABLE2 = {
    "none": {"livi": (67.0, 14.73), "pandora": (76.4, 22.99)},
    "input": {"livi": (67.9, 15.12), "pandora": (77.9, 25.52)},
}
# Accuracy at 5 degrees in %, SD of the predictions in degrees, on LiVi-Set (``livi``) and
# PandoraDriving (``pandora``). Keys: the experiment, then the row's tag value (``loss`` for
# table1, ``fusion`` for table2 and table3).
PAPER_VALUES: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "table1": {
        "mae": {"livi": (66.3, 5.34), "pandora": (72.2, 9.58)},
        "mse": {"livi": (56.3, 12.97), "pandora": (69.4, 15.34)},
        "steeringloss": {"livi": (61.8, 16.37), "pandora": (69.7, 15.57)},
        "steeringloss2": {"livi": (67.0, 14.73), "pandora": (76.4, 22.99)},
    },
    "table2": _TABLE2,
    "recipe": _TABLE2,  # Table 2 on the recipe (conf/experiment/recipe.yaml)
    "table3": {
        "input": {"livi": (67.9, 15.12), "pandora": (77.9, 25.52)},
        "conv1": {"livi": (68.0, 15.07), "pandora": (75.5, 23.67)},
        "conv2": {"livi": (68.0, 14.90), "pandora": (72.3, 26.20)},
        "conv3": {"livi": (68.6, 14.75), "pandora": (78.1, 21.92)},
        "conv4": {"livi": (68.4, 15.10), "pandora": (77.2, 22.73)},
        "conv5": {"livi": (68.5, 14.91), "pandora": (75.5, 22.14)},
    },
}
PAPER_NOTE = "paper: the published value (Wan, Song, Lu); '-' where the paper has none."


def published(experiment: str, row: str, dataset: str, metric: str) -> float | None:
    """The paper's value of ``metric`` (one of ``PAPER_METRICS``) for that cell, or None."""
    pair = PAPER_VALUES.get(experiment, {}).get(row, {}).get(dataset)
    return None if pair is None else pair[PAPER_METRICS.index(metric)]


def dataset_label(name: str) -> str:
    return DATASET_LABELS.get(name, name)


def order_datasets(names: Iterable[str]) -> list[str]:
    """``names`` without repeats, the paper's data sets first, the others alphabetically."""
    names = list(dict.fromkeys(names))
    return [d for d in PAPER_DATASETS if d in names] + sorted(
        d for d in names if d not in PAPER_DATASETS
    )
