"""Camera calibration from chessboard photos: intrinsics and distortion for the folder format
(the core of ``python -m steerlab.calibrate``).

    from steerlab.data.chessboard import calibrate_from_images
    result = calibrate_from_images("photos/", pattern=(9, 6))
    result.write("calibration.yaml")

``pattern`` counts the board's **inner corners** per row and per column (where four squares
meet), not its squares: a board of 10 x 7 squares has ``pattern=(9, 6)``. The photos are read
in name order; a photo that cannot be decoded, shows no complete board, or differs in size from
the first photo used is skipped with its reason. OpenCV's ``findChessboardCorners`` finds the
corners, ``cornerSubPix`` refines them (with a window sized to the squares' spacing) and
``calibrateCamera`` fits fx, fy, cx, cy and the 5 coefficients k1, k2, p1, p2, k3. The file
written is the calibration YAML that ``steerlab.data.calibration.read_calibration`` reads, plus
``rms_px``, ``boards_used`` and ``pattern``.
"""

from __future__ import annotations

import sys
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from steerlab.data.calibration import write_calibration
from steerlab.data.camera import Intrinsics
from steerlab.errors import ConfigError, DataError

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp")
MIN_BOARDS = 3
OUTPUTS = ("text", "json")
# No CALIB_CB_FAST_CHECK: it is known to reject real boards (small squares, outdoor light);
# without it a photo without a board costs more time (seconds on a 12-megapixel photo).
DETECT_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
MAX_SUBPIX_HALF_WINDOW = 11  # OpenCV's usual (11, 11); smaller where the squares are small


@dataclass
class CalibrationResult:
    """What ``calibrate_from_images`` found.

    ``intrinsics`` apply to the photos' full size; ``distortion`` is OpenCV's
    ``[k1, k2, p1, p2, k3]``; ``rms`` is the RMS reprojection error in pixels over all corners
    of the ``used`` photos; ``skipped`` lists ``(photo, reason)``.
    """

    intrinsics: Intrinsics
    distortion: np.ndarray
    rms: float
    used: list[Path]
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    pattern: tuple[int, int] = (9, 6)

    @property
    def camera_matrix(self) -> np.ndarray:
        """The 3x3 matrix K that OpenCV's functions take."""
        i = self.intrinsics
        return np.array([[i.fx, 0.0, i.cx], [0.0, i.fy, i.cy], [0.0, 0.0, 1.0]])

    def write(self, path: str | Path) -> Path:
        """Write the calibration YAML of steerlab's folder format (creating its folder)."""
        path = Path(path)
        if path.is_dir():
            raise ConfigError(
                f"out={path} is a folder; give a file such as {path}/calibration.yaml"
            )
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_calibration(
                path,
                self.intrinsics,
                [float(x) for x in self.distortion],
                rms_px=float(self.rms),
                boards_used=len(self.used),
                pattern=[int(n) for n in self.pattern],
            )
        except OSError as exc:
            raise DataError(f"out={path}: cannot write the calibration file ({exc})") from None
        return path


def check_pattern(pattern: object) -> tuple[int, int]:
    """``pattern`` as ``(corners per row, corners per column)``, or ``ConfigError`` naming it."""
    hint = (
        "give two integers >= 2, the inner corners per row and per column "
        "(a board of 10x7 squares is pattern=[9,6])"
    )
    if isinstance(pattern, (str, bytes)) or not isinstance(pattern, Sequence):
        raise ConfigError(f"pattern={pattern!r} is not valid; {hint}")
    values = list(pattern)
    if len(values) != 2:
        raise ConfigError(f"pattern={values} has {len(values)} values; {hint}")
    if not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in values):
        raise ConfigError(f"pattern={values} is not valid; {hint}")
    if min(values) < 2:
        raise ConfigError(f"pattern={values} is not valid; {hint}")
    return int(values[0]), int(values[1])


def list_images(images_dir: str | Path) -> list[Path]:
    """The image files (jpg, jpeg, png, bmp; any case) directly in ``images_dir``, by name."""
    folder = Path(images_dir)
    if not folder.exists():
        raise DataError(f"images={folder}: folder not found")
    if not folder.is_dir():
        raise DataError(f"images={folder}: not a folder (give the folder of chessboard photos)")
    files = sorted(
        p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS
    )
    if not files:
        raise DataError(
            f"images={folder}: no photos found (looked for {', '.join(IMAGE_EXTENSIONS)})"
        )
    return files


def read_gray(path: Path) -> np.ndarray | None:
    """The photo as 8-bit grey levels, or ``None`` if it cannot be decoded."""
    try:
        buf = np.fromfile(path, dtype=np.uint8)
        img = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE) if buf.size else None
    except (OSError, cv2.error):
        return None
    return img if img is not None and img.size else None


def find_corners(gray: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners ``(N, 1, 2)`` float32 in OpenCV's order, or ``None``."""
    found, corners = cv2.findChessboardCorners(gray, pattern, flags=DETECT_FLAGS)
    if not found or corners is None or len(corners) != pattern[0] * pattern[1]:
        return None
    # cornerSubPix's window must stay inside the squares around each corner: a window reaching
    # the next corner pulls the estimate towards it (the usual (11, 11) fails on small boards).
    grid = corners.reshape(pattern[1], pattern[0], 2)
    spacing = min(
        np.linalg.norm(np.diff(grid, axis=0), axis=-1).min(),
        np.linalg.norm(np.diff(grid, axis=1), axis=-1).min(),
    )
    half = int(np.clip(np.floor(0.5 * spacing), 2, MAX_SUBPIX_HALF_WINDOW))
    return cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), SUBPIX_CRITERIA)


def board_points(pattern: tuple[int, int], square_size: float) -> np.ndarray:
    """The inner corners on the board plane, ``(N, 3)`` float32, in the detector's order."""
    cols, rows = pattern
    jj, ii = np.mgrid[0:rows, 0:cols]
    pts = np.stack([ii, jj, np.zeros_like(ii)], axis=-1).reshape(-1, 3)
    return (pts * square_size).astype(np.float32)


def calibrate_from_images(
    images_dir: str | Path,
    pattern: Sequence[int] = (9, 6),
    square_size: float = 1.0,
    progress: bool = False,
) -> CalibrationResult:
    """Calibrate a camera from the chessboard photos in ``images_dir``.

    ``pattern`` = inner corners per row and per column (OpenCV's ``patternSize``);
    ``square_size`` is the side of a square in any unit (it scales the board poses only, not
    the intrinsics). Needs the board in at least 3 photos of one size.
    """
    pattern = check_pattern(pattern)
    if isinstance(square_size, bool) or not isinstance(square_size, int | float):
        raise ConfigError(f"square_size={square_size!r} is not valid; give a positive number")
    if not square_size > 0:
        raise ConfigError(f"square_size={square_size} is not valid; give a positive number")
    folder = Path(images_dir)
    files = list_images(folder)
    files_iter = tqdm(
        files, desc="chessboards", unit="photo", file=sys.stderr, disable=not progress
    )
    board = board_points(pattern, float(square_size))
    found = detect_boards(files_iter, pattern)
    if len(found.used) < MIN_BOARDS:
        raise DataError(_too_few_boards(folder, len(files), pattern, found))
    intrinsics, dist, rms = _fit_camera(folder, board, found)
    return CalibrationResult(
        intrinsics=intrinsics,
        distortion=dist,
        rms=rms,
        used=found.used,
        skipped=found.skipped,
        pattern=pattern,
    )


@dataclass
class Boards:
    """What ``detect_boards`` found: the ``used`` photos and their corners (``image_points``),
    the ``skipped`` ones with their reasons (and their ``counts`` by kind), the photos'
    ``size`` (``(width, height)`` of the first photo used; None if none was)."""

    used: list[Path] = field(default_factory=list)
    image_points: list[np.ndarray] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    counts: Counter[str] = field(default_factory=Counter)
    size: tuple[int, int] | None = None


def detect_boards(files: Iterable[Path], pattern: tuple[int, int]) -> Boards:
    """Find the board in each photo, in order; a photo that cannot be decoded, differs in size
    from the first photo used or shows no complete board is skipped with its reason."""
    out = Boards()
    board_name = f"{pattern[0]}x{pattern[1]}"
    for path in files:
        gray = read_gray(path)
        if gray is None:
            out.skipped.append((path, "cannot be decoded as an image"))
            out.counts["not decodable"] += 1
            continue
        this_size = (gray.shape[1], gray.shape[0])
        size = out.size
        if size is not None and this_size != size:
            out.skipped.append(
                (
                    path,
                    f"size {this_size[0]}x{this_size[1]} differs from the first photo used "
                    f"({out.used[0].name}, {size[0]}x{size[1]})",
                )
            )
            out.counts["of another size"] += 1
            continue
        corners = find_corners(gray, pattern)
        if corners is None:
            out.skipped.append((path, f"no complete {board_name} chessboard (inner corners) found"))
            out.counts["without the board"] += 1
            continue
        out.size = size or this_size
        out.used.append(path)
        out.image_points.append(corners)
    return out


def _too_few_boards(folder: Path, n_files: int, pattern: tuple[int, int], found: Boards) -> str:
    """Why the photos cannot calibrate: how many show the board, why the others were skipped
    and, if some showed no board, that ``pattern`` counts inner corners."""
    detail = "; ".join(f"{n} {kind}" for kind, n in found.counts.items())
    msg = (
        f"images={folder}: found the {pattern[0]}x{pattern[1]} chessboard in "
        f"{len(found.used)} of {n_files} photos, need at least {MIN_BOARDS}"
    )
    msg += f" ({detail})" if detail else ""
    if found.counts["without the board"] and min(pattern) > 2:
        msg += (
            ". pattern counts inner corners (where four squares meet) per row and column, "
            f"not squares: a board of {pattern[0]}x{pattern[1]} squares has "
            f"pattern=[{pattern[0] - 1},{pattern[1] - 1}]"
        )
    return msg


def _fit_camera(
    folder: Path, board: np.ndarray, found: Boards
) -> tuple[Intrinsics, np.ndarray, float]:
    """OpenCV's ``calibrateCamera`` on the boards found: the intrinsics, the 5 distortion
    coefficients and the RMS reprojection error (px); ``DataError`` if it fails."""
    size = found.size
    assert size is not None
    try:
        rms, K, dist, _, _ = cv2.calibrateCamera(
            [board] * len(found.used), found.image_points, size, None, None
        )
    except cv2.error as exc:
        msg = str(exc).strip().splitlines()[-1]
        raise DataError(f"images={folder}: calibration failed ({msg})") from None
    if not np.all(np.isfinite(K)) or not np.isfinite(rms):
        raise DataError(
            f"images={folder}: calibration did not converge; use photos of the board at "
            "several tilts and positions"
        )
    intrinsics = Intrinsics(
        float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), size[0], size[1]
    )
    return intrinsics, np.asarray(dist, dtype=np.float64).reshape(-1)[:5], float(rms)
