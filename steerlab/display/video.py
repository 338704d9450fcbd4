"""MP4s with steering overlaid (OpenCV's ``mp4v`` encoder, no external tools): a closed-loop
drive (``DriveVideo``: the camera view with predicted vs expert steering and the interventions)
and the predictions over a recording (``SteeringOverlayVideo``, ``python -m steerlab.predict``)."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import cv2
import numpy as np

from steerlab.errors import SteerlabError, is_write_error, write_error
from steerlab.files import temporary_name

#: Steering-wheel angle at the ends of the overlay's gauge (degrees).
GAUGE_RANGE_DEG = 90.0
_PANEL_H = 64
_FLASH_S = 1.5


def open_mp4_writer(path: Path, fps: float, size: tuple[int, int]) -> cv2.VideoWriter:
    """An OpenCV writer of ``size`` = (width, height) BGR frames to an ``mp4v`` MP4 file."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), size)
    if not writer.isOpened():
        raise SteerlabError(f"{path}: OpenCV cannot write MP4 (mp4v) video here")
    return writer


class _Mp4File:
    """An MP4 being written, ``size`` = (width, height) frames at ``fps``, whole or not at
    all: the frames go to a temporary file beside ``path``, which ``close`` checks (OpenCV's
    writer drops frames silently on a full disk: the file must hold every frame written) and
    renames to ``path``; ``abort`` (or leaving the ``with`` block on an error) removes it.
    ``frames`` counts what was written."""

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.size = (int(size[0]), int(size[1]))
        self.fps = float(fps)
        self.frames = 0
        self._tmp = temporary_name(self.path)
        self._writer = open_mp4_writer(self._tmp, self.fps, self.size)

    def close(self) -> Path:
        self._writer.release()
        try:
            found = _frame_count(self._tmp)
            if found != self.frames:
                free = shutil.disk_usage(self._tmp.parent).free
                if free < 1 << 20:  # OpenCV does not say why: a full disk is the usual reason
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
                raise SteerlabError(
                    f"{self.path}: the MP4 writer stored {found} of {self.frames} frames; "
                    "nothing half-written was kept"
                )
            os.replace(self._tmp, self.path)
        except BaseException as exc:
            self._tmp.unlink(missing_ok=True)
            if is_write_error(exc):
                raise write_error(exc, self.path, "the video") from None
            raise
        return self.path

    def abort(self) -> None:
        """Stop writing and remove the unfinished file."""
        self._writer.release()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _frame_count(path: Path) -> int:
    """The frames an MP4 file holds, as OpenCV reads it back (0 when it cannot)."""
    if not path.is_file() or path.stat().st_size == 0:
        return 0
    cap = cv2.VideoCapture(str(path))
    try:
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()


class DriveVideo(_Mp4File):
    """Write frames of a drive: ``add(image, info)`` per frame (``drive_episode``'s ``on_frame``
    information), ``close()`` at the end. Frames are the camera image scaled by ``scale``
    above a panel with two gauges (green: the policy's command, white: the expert's) and a
    status line; an intervention turns the border red for 1.5 s and names its cause."""

    def __init__(self, path: str | Path, fps: float, width: int, height: int, scale: int = 2):
        self.scale = int(scale)
        super().__init__(path, fps, (width * self.scale, height * self.scale + _PANEL_H))

    def add(self, image: np.ndarray, info: dict) -> None:
        w, h = self.size
        cam = cv2.resize(image, (w, h - _PANEL_H), interpolation=cv2.INTER_NEAREST)[
            ..., ::-1
        ]  # RGB -> BGR
        frame = np.zeros((h, w, 3), np.uint8)
        frame[: h - _PANEL_H] = cam
        st = info["state"]
        events = info.get("events") or []
        recent = [k for f, k in events if 0 <= self.frames - f < _FLASH_S * self.fps]
        self._gauges(frame, info["command_deg"], info["expert_deg"])
        mode = "MODEL" if info["in_control"] else "TAKEOVER"
        text = (
            f"t {st.time_s:5.1f}s  {mode:8s} pred {info['command_deg']:+6.1f}  "
            f"expert {info['expert_deg']:+6.1f} deg  path err {st.path_error_m:+.2f} m  "
            f"{st.speed_mps * 3.6:3.0f} km/h  interventions {len(events)}"
        )
        cv2.putText(
            frame,
            text,
            (6, h - 8),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.36,
            (230, 230, 230),
            1,
            cv2.LINE_AA,
        )
        if recent:
            cv2.rectangle(frame, (1, 1), (w - 2, h - _PANEL_H - 2), (0, 0, 255), 4)
            cv2.putText(
                frame,
                f"INTERVENTION: {recent[-1]}",
                (12, 28),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.7,
                (0, 0, 255),
                2,
                cv2.LINE_AA,
            )
        self._writer.write(frame)
        self.frames += 1

    def _gauges(self, frame: np.ndarray, pred: float, expert: float) -> None:
        w, h = self.size
        y0 = h - _PANEL_H + 10
        x0, x1 = 20, w - 20
        cv2.line(frame, (x0, y0 + 12), (x1, y0 + 12), (120, 120, 120), 1)
        mid = (x0 + x1) // 2
        for tick in (-GAUGE_RANGE_DEG, -45, 0, 45, GAUGE_RANGE_DEG):
            x = int(mid + tick / GAUGE_RANGE_DEG * (x1 - mid))
            cv2.line(frame, (x, y0 + 6), (x, y0 + 18), (120, 120, 120), 1)

        def needle(value, colour, dy):
            v = float(np.clip(value, -GAUGE_RANGE_DEG, GAUGE_RANGE_DEG))
            x = int(mid + v / GAUGE_RANGE_DEG * (x1 - mid))
            cv2.line(frame, (mid, y0 + dy), (x, y0 + dy), colour, 5)

        needle(expert, (235, 235, 235), 4)
        needle(pred, (60, 220, 60), 20)


class SteeringOverlayVideo(_Mp4File):
    """Write a recording's frames with the predicted steering drawn on them: ``add(image,
    steering_deg, timestamp_s, index)`` per frame (RGB, ``width`` x ``height``), ``close()`` at
    the end. The bottom of each frame is darkened under a steering wheel turned by the angle, a
    gauge (green needle from the centre, ticks at 0, +-45 and +-90 degrees; negative = left)
    and the value in degrees; ``box`` = (top, bottom, left, right) outlines the part of the frame
    the network sees (its crop)."""

    def __init__(
        self,
        path: str | Path,
        fps: float,
        width: int,
        height: int,
        box: tuple[int, int, int, int] | None = None,
    ):
        super().__init__(path, fps, (width, height))
        self.box = box
        self._k = max(0.5, height / 720.0)  # drawing scale: 1 at 720 rows

    def add(self, image: np.ndarray, steering_deg: float, timestamp_s: float, index: int) -> None:
        w, h = self.size
        if image.shape[:2] != (h, w):
            raise SteerlabError(
                f"{self.path}: frame {index} is {image.shape[1]}x{image.shape[0]}, "
                f"the video is {w}x{h}"
            )
        frame = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)  # a copy: the caller's image is kept
        k = self._k
        lw = max(1, int(round(2 * k)))
        if self.box is not None:
            r0, r1, c0, c1 = self.box
            cv2.rectangle(frame, (c0, r0), (c1 - 1, r1 - 1), (200, 200, 200), 1)
        band = int(round(110 * k))
        y0 = max(0, h - band)
        np.right_shift(frame[y0:], 1, out=frame[y0:])  # darken the panel
        value = float(steering_deg)
        r = int(round(38 * k))
        cx, cy = int(round(20 * k)) + r, y0 + band // 2
        self._wheel(frame, value, (cx, cy), r, lw)
        x0, x1 = cx + r + int(round(30 * k)), w - int(round(20 * k))
        self._gauge(frame, value, x0, x1, y0 + int(round(30 * k)))
        font = cv2.FONT_HERSHEY_SIMPLEX
        ty = y0 + int(round(78 * k))
        white, grey = (255, 255, 255), (210, 210, 210)
        cv2.putText(
            frame, f"steering {value:+7.2f} deg", (x0, ty), font, 0.9 * k, white, lw, cv2.LINE_AA
        )
        what = f"t {timestamp_s:8.2f} s   frame {index}"
        tx = (x0 + x1) // 2 + int(round(40 * k))
        cv2.putText(frame, what, (tx, ty), font, 0.6 * k, grey, 1, cv2.LINE_AA)
        self._writer.write(frame)
        self.frames += 1

    @staticmethod
    def _wheel(frame: np.ndarray, value: float, centre: tuple[int, int], r: int, lw: int) -> None:
        """The steering wheel: a rim of radius ``r`` and its spokes turned by ``value`` degrees
        (negative = left)."""
        cx, cy = centre
        green = (60, 220, 60)
        cv2.circle(frame, (cx, cy), r, (235, 235, 235), lw, cv2.LINE_AA)
        a = np.radians(value)
        for sign in (-1, 1):
            dx, dy = sign * r * np.cos(a), sign * r * np.sin(a)
            cv2.line(frame, (cx, cy), (int(cx + dx), int(cy + dy)), green, lw, cv2.LINE_AA)
        tip = (int(cx + r * np.sin(a)), int(cy - r * np.cos(a)))
        cv2.line(frame, (cx, cy), tip, green, lw, cv2.LINE_AA)

    def _gauge(self, frame: np.ndarray, value: float, x0: int, x1: int, gy: int) -> None:
        """The gauge on row ``gy`` from ``x0`` to ``x1``: ticks at 0, +-45 and +-90 degrees, the
        ends labelled, a green needle from the centre to ``value`` (clipped to the range)."""
        k = self._k
        clipped = float(np.clip(value, -GAUGE_RANGE_DEG, GAUGE_RANGE_DEG))
        mid = (x0 + x1) // 2
        cv2.line(frame, (x0, gy), (x1, gy), (150, 150, 150), 1)
        for tick in (-GAUGE_RANGE_DEG, -45, 0, 45, GAUGE_RANGE_DEG):
            x = int(mid + tick / GAUGE_RANGE_DEG * (x1 - mid))
            cv2.line(frame, (x, gy - int(8 * k)), (x, gy + int(8 * k)), (150, 150, 150), 1)
        x = int(mid + clipped / GAUGE_RANGE_DEG * (x1 - mid))
        cv2.line(frame, (mid, gy), (x, gy), (60, 220, 60), max(2, int(round(6 * k))))
        font = cv2.FONT_HERSHEY_SIMPLEX
        for label, lx in (
            (f"-{GAUGE_RANGE_DEG:.0f} left", x0),
            (f"+{GAUGE_RANGE_DEG:.0f} right", x1),
        ):
            (tw, _), _ = cv2.getTextSize(label, font, 0.45 * k, 1)
            tx = lx if lx == x0 else lx - tw
            ty = gy - int(14 * k)
            cv2.putText(frame, label, (tx, ty), font, 0.45 * k, (170, 170, 170), 1, cv2.LINE_AA)


def mp4_frame_count(path: str | Path) -> int:
    """Frames in a video file as OpenCV decodes them (every frame is read)."""
    cap = cv2.VideoCapture(str(path))
    n = 0
    try:
        while True:
            ok, _ = cap.read()
            if not ok:
                return n
            n += 1
    finally:
        cap.release()
