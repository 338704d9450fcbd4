"""MP4 of a closed-loop drive: the camera view with predicted vs expert steering and the
interventions overlaid (OpenCV's ``mp4v`` encoder, no external tools)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from steerlab.errors import SteerlabError

#: Steering-wheel angle at the ends of the overlay's gauge (degrees).
GAUGE_RANGE_DEG = 90.0
_PANEL_H = 64
_FLASH_S = 1.5


class DriveVideo:
    """Write frames of a drive: ``add(image, info)`` per frame (``drive_episode``'s ``on_frame``
    information), ``close()`` at the end. Frames are the camera image scaled by ``scale``
    above a panel with two gauges (green: the policy's command, white: the expert's) and a
    status line; an intervention turns the border red for 1.5 s and names its cause."""

    def __init__(self, path: str | Path, fps: float, width: int, height: int, scale: int = 2):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.scale = int(scale)
        self.size = (width * self.scale, height * self.scale + _PANEL_H)
        self.fps = float(fps)
        self.frames = 0
        self._writer = cv2.VideoWriter(
            str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, self.size
        )
        if not self._writer.isOpened():
            raise SteerlabError(f"{self.path}: OpenCV cannot write MP4 (mp4v) video here")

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

    def close(self) -> Path:
        self._writer.release()
        return self.path

    def __enter__(self) -> DriveVideo:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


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
