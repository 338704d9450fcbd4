"""The catalog of data set sources: what ``dataset=<name>`` names.

It sits above both the readers (``steerlab.data.dataset_sources``) and the simulator
(``steerlab.sim.sim_source``), so that neither imports the other's layer.
"""

from __future__ import annotations

from steerlab.data.dataset_sources import (
    DatasetSource,
    FolderSource,
    LiviSource,
    PandoraSource,
    UdacitySimSource,
    UdacitySource,
)
from steerlab.errors import ConfigError, check_choice, key_scope
from steerlab.sim.sim_source import SimSource

#: ``dataset.name`` -> source class
SOURCES: dict[str, type[DatasetSource]] = {
    "sim": SimSource,
    "folder": FolderSource,
    "livi": LiviSource,
    "pandora": PandoraSource,
    "udacity": UdacitySource,
    "udacity_sim": UdacitySimSource,
}


def generator_version(dataset_name: object) -> int | None:
    """The version of the generator of data set ``dataset_name`` (its source's
    ``generator_version``: a new version makes other data, so a run on the old data is another
    result, ``runs.fingerprints.results_fingerprint``); None: not generated, or no source."""
    source = SOURCES.get(str(dataset_name))
    return None if source is None else source.generator_version


def source_from_config(dataset: dict) -> DatasetSource:
    """The source a ``dataset:`` config block describes (its ``name`` picks the reader;
    ``progress`` switches progress bars). A ``ConfigError`` names the entry of ``dataset``
    (``dataset.root``, ``dataset.sim: ...``; a reader's unknown options: ``dataset=NAME``)."""
    params = dict(dataset)
    name = params.pop("name", None)
    progress = bool(params.pop("progress", True))
    with key_scope({"": "dataset", "options": f"dataset={name}"}):
        check_choice("name", name, SOURCES)
        try:
            source = SOURCES[name](**params)
        except TypeError as exc:
            raise ConfigError(f"dataset={name}: {exc}") from None
    source.progress = progress
    return source
