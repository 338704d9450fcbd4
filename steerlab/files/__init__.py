"""Writing files whole or not at all, and the manifests that say a folder is whole.

Every file steerlab writes (checkpoints, ``run_state.json``, exports, predictions, plots,
videos, data sets, caches) goes through ``atomic``: it is written under a temporary name in its
destination folder and renamed over the final name (``os.replace``) only once complete; a
failed write removes what it began and names the file and the reason (``OutputWriteError``).
``manifest`` records a written folder's files (sizes, digests), written last, and checks them
when the folder is opened again.
"""

from steerlab.files.atomic import (
    atomic_dir,
    atomic_path,
    remove_stale_temporaries,
    temporary_name,
    write_bytes,
    write_json,
    write_text,
)
from steerlab.files.manifest import (
    MANIFEST_FILE,
    Manifest,
    ManifestMismatch,
    check_manifest,
    write_manifest,
)

__all__ = [
    "MANIFEST_FILE",
    "Manifest",
    "ManifestMismatch",
    "atomic_dir",
    "atomic_path",
    "check_manifest",
    "remove_stale_temporaries",
    "temporary_name",
    "write_bytes",
    "write_json",
    "write_manifest",
    "write_text",
]
