"""Frame sources for prediction: a video file or a folder of images, as ``(index, timestamp_s,
rgb)`` tuples (``rgb``: (H, W, 3) uint8, RGB: OpenCV's BGR is converted here, at the edge, for
the streaming step, ``inference.streaming``).

* ``iter_video``: every frame OpenCV decodes (MP4, AVI, ...); timestamps from
  ``CAP_PROP_POS_MSEC``, else index / frame rate.
* ``iter_image_folder``: ``.jpg``/``.jpeg``/``.png`` in numeric-aware name order (``frame_9``
  before ``frame_10``); timestamps index / ``fps``; all of one size.
* ``open_source``: a checked ``FrameSource`` for a path (either kind).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from steerlab.errors import ConfigError, DataError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")

Frame = tuple[int, float, np.ndarray]


def natural_name_key(name: str) -> tuple:
    """Sort key of file names with their digit runs compared as numbers (``img_9.png`` before
    ``img_10.png``), case-insensitive."""
    parts = re.split(r"(\d+)", name.lower())
    return tuple(int(p) if i % 2 else p for i, p in enumerate(parts))


def image_files(folder: str | Path) -> list[Path]:
    """The ``.jpg``/``.jpeg``/``.png`` files directly in ``folder`` (hidden ones skipped), in
    numeric-aware name order."""
    files = [
        p
        for p in Path(folder).iterdir()
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
    ]
    return sorted(files, key=lambda p: natural_name_key(p.name))


def iter_image_folder(
    folder: str | Path, fps: float = 10.0, max_frames: int | None = None
) -> Iterator[Frame]:
    """``(index, index / fps, rgb)`` for the images of ``folder`` (``image_files`` order).

    Raises ``DataError`` naming the file for an image OpenCV cannot decode or one whose size
    differs from the first image's, ``ConfigError`` for a folder without images."""
    folder = Path(folder)
    files = image_files(folder)
    if not files:
        raise ConfigError(f"source={folder}: no {'/'.join(IMAGE_SUFFIXES)} images in this folder")
    if max_frames is not None:
        files = files[: int(max_frames)]
    first: tuple[Path, tuple[int, int]] | None = None
    for i, path in enumerate(files):
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataError(f"source={folder}: image {path.name} could not be decoded")
        size = (bgr.shape[1], bgr.shape[0])
        if first is None:
            first = (path, size)
        elif size != first[1]:
            raise DataError(
                f"source={folder}: image {path.name} is {size[0]}x{size[1]} but "
                f"{first[0].name} is {first[1][0]}x{first[1][1]}; all frames of a folder must "
                "have one size"
            )
        yield i, i / float(fps), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def iter_video(
    path: str | Path, max_frames: int | None = None, fps: float | None = None
) -> Iterator[Frame]:
    """``(index, timestamp_s, rgb)`` of every frame OpenCV decodes from a video file.

    Timestamps are the decoder's (``CAP_PROP_POS_MSEC``) when it gives increasing ones,
    otherwise index / frame rate (the file's, else ``fps``, else 10)."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise ConfigError(f"source={path}: not a video OpenCV can read")
    rate = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    if not (np.isfinite(rate) and rate > 0):
        rate = float(fps or 10.0)
    use_msec = True  # until the decoder's clock fails (missing or not increasing)
    last = 0.0
    i = 0
    try:
        while max_frames is None or i < max_frames:
            ok, bgr = cap.read()
            if not ok:
                break
            t = float(cap.get(cv2.CAP_PROP_POS_MSEC)) / 1000.0
            if use_msec and not (np.isfinite(t) and (t > last if i > 0 else t >= 0)):
                use_msec = False
            if not use_msec:
                t = last + 1.0 / rate if i > 0 else 0.0
            last = t
            yield i, t, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            i += 1
    finally:
        cap.release()


@dataclass
class FrameSource:
    """A recording to predict on: a video file or a folder of images (``open_source``)."""

    path: Path
    kind: str  # "video" | "images"
    fps: float  # the video's frame rate, or the ``fps`` given for a folder
    max_frames: int | None = None

    def __iter__(self) -> Iterator[Frame]:
        if self.kind == "images":
            return iter_image_folder(self.path, self.fps, self.max_frames)
        return iter_video(self.path, self.max_frames, self.fps)


def open_source(path: str | Path, fps: float = 10.0, max_frames: int | None = None) -> FrameSource:
    """A ``FrameSource`` for ``path`` (checked: a folder with images, or a video OpenCV opens
    and decodes a frame of). ``fps`` is the frame rate of a folder (and of a video that
    declares none)."""
    path = Path(path).expanduser()
    if not float(fps) > 0:
        raise ConfigError(f"fps={fps} must be > 0 (frames per second of an image folder)")
    if max_frames is not None and int(max_frames) < 1:
        raise ConfigError(f"max_frames={max_frames} must be >= 1 or null (all frames)")
    max_frames = None if max_frames is None else int(max_frames)
    if path.is_dir():
        if not image_files(path):
            raise ConfigError(f"source={path}: no {'/'.join(IMAGE_SUFFIXES)} images in this folder")
        return FrameSource(path, "images", float(fps), max_frames)
    if not path.exists():
        raise ConfigError(f"source={path}: no such file or folder")
    cap = cv2.VideoCapture(str(path))
    try:
        readable = cap.isOpened() and cap.read()[0]
        declared = float(cap.get(cv2.CAP_PROP_FPS) or 0.0) if readable else 0.0
    finally:
        cap.release()
    if not readable:
        raise ConfigError(
            f"source={path}: neither a video OpenCV can decode nor a folder of "
            f"{'/'.join(IMAGE_SUFFIXES)} images"
        )
    rate = declared if np.isfinite(declared) and declared > 0 else float(fps)
    return FrameSource(path, "video", rate, max_frames)
