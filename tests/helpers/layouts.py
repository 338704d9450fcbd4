"""Fixture trees in the exact on-disk layouts of the data sets users have (shared/formats.md):
real JPEG files, the exact CSV/txt formats. Each writer returns the ground truth it wrote, in
the data set's own units, so tests check the readers' conversions against it.

Written from the format description, independently of the readers.
"""

from __future__ import annotations

import math
from datetime import datetime, timedelta
from pathlib import Path

import cv2
import numpy as np


def write_jpeg(path: Path, width: int, height: int, value: float, seed: int = 0) -> Path:
    """A real JPEG whose brightness pattern shifts with ``value`` (so frames differ), with
    pixel noise (uniform, +-14: integer arithmetic keeps a 640x480 frame at a few ms)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, width, dtype=np.float32)[None, :]
    y = np.linspace(0, 1, height, dtype=np.float32)[:, None]
    base = (80 + 60 * np.sin(6 * x + np.float32(value / 10)) + 40 * y).astype(np.int16)
    img = rng.integers(-14, 15, (height, width, 3), dtype=np.int16)
    img += base[..., None]
    path.parent.mkdir(parents=True, exist_ok=True)
    ok = cv2.imwrite(str(path), np.clip(img, 0, 255).astype(np.uint8))
    assert ok, path
    return path


# --------------------------------------------------------------------------- LiVi-Set
def write_livi(
    root: Path,
    lengths: dict[str, dict[str, int]],
    hires: bool = False,
    labelled_test: bool = False,
    seed: int = 0,
) -> dict[str, dict[str, np.ndarray]]:
    """dbnet-2018 layout: ``<split>/<i>/{dvr_66x200,dvr_1920x1080,points_16384}/<n>.*`` and
    ``behavior.csv`` (no header, ``angle,speed``: degrees, km/h; line i is image (i-1).jpg).
    The test split has no behavior.csv unless ``labelled_test``. Returns
    ``{"<split>/<i>": {"angle": deg, "speed": km/h}}``."""
    rng = np.random.default_rng(seed)
    truth = {}
    for split, seqs in lengths.items():
        for name, n in seqs.items():
            d = root / split / name
            angle = np.round(rng.uniform(-45, 45, n), 2)
            speed = np.round(rng.uniform(0, 60, n), 1)
            for i in range(n):
                write_jpeg(d / "dvr_66x200" / f"{i}.jpg", 200, 66, angle[i], seed + i)
                if hires:
                    write_jpeg(d / "dvr_1920x1080" / f"{i}.jpg", 1920, 1080, angle[i], i)
                (d / "points_16384").mkdir(parents=True, exist_ok=True)
                (d / "points_16384" / f"{i}.las").write_bytes(b"LASF" + bytes(60))
            if split != "test" or labelled_test:
                text = "".join(f"{a},{s}\n" for a, s in zip(angle, speed, strict=True))
                (d / "behavior.csv").write_text(text)
            truth[f"{split}/{name}"] = {"angle": angle, "speed": speed}
    return truth


# --------------------------------------------------------------------------- PandoraDriving
PANDORA_FIELDS = (
    "FrameID",
    "navID",
    "Gear_Position",
    "Break_Position",
    "Steer_Position",
    "Throttle_Position",
    "Matched_navID",
)


def pandora_record(values: dict[str, float], header: str) -> str:
    """One 8-line record: a header line, then ``name<TAB>:<TAB>value`` lines."""
    return header + "\n" + "".join(f"{k}\t:\t{values[k]}\n" for k in PANDORA_FIELDS)


def write_pandora(
    root: Path, lengths: dict[str, dict[str, int]], seed: int = 0
) -> dict[str, dict[str, np.ndarray]]:
    """``<split>/<seq>/match.txt`` (8-line records), ``00/%08d.jpg`` (1280x720, named by
    Matched_navID), ``pcd/%08d.pcd``. Test sequences have no match.txt. Returns per sequence
    the raw ``Steer_Position``, ``Break_Position``, ``Throttle_Position``, ``FrameID`` and
    ``image`` numbers, in record order."""
    rng = np.random.default_rng(seed)
    truth = {}
    for split, seqs in lengths.items():
        for name, n in seqs.items():
            d = root / split / name
            frame_id = 1000 + np.arange(n)
            nav = 5000 + 3 * np.arange(n)  # images are not numbered like records
            wheel_deg = rng.uniform(-100, 100, n)
            if n > 2:
                wheel_deg[1] = 300.0  # beyond the clip after the -12 degree offset
            steer = np.round((wheel_deg + 12) * math.pi / 180 * 1000, 3)
            brake = rng.integers(50, 100, n)
            throttle = rng.integers(0, 100, n)
            for i in range(n):
                write_jpeg(d / "00" / f"{nav[i]:08d}.jpg", 1280, 720, wheel_deg[i], i)
                (d / "pcd").mkdir(parents=True, exist_ok=True)
                (d / "pcd" / f"{nav[i]:08d}.pcd").write_text("# .PCD v0.7\n")
            if split != "test":
                records = [
                    pandora_record(
                        {
                            "FrameID": int(frame_id[i]),
                            "navID": int(nav[i]) + 1,
                            "Gear_Position": 3,
                            "Break_Position": int(brake[i]),
                            "Steer_Position": float(steer[i]),
                            "Throttle_Position": int(throttle[i]),
                            "Matched_navID": int(nav[i]),
                        },
                        f"record\t{i}",
                    )
                    for i in range(n)
                ]
                (d / "match.txt").write_text("".join(records))
            truth[f"{split}/{name}"] = {
                "Steer_Position": steer,
                "Break_Position": brake,
                "Throttle_Position": throttle,
                "FrameID": frame_id,
                "image": nav,
            }
    return truth


# --------------------------------------------------------------------------- Udacity challenge 2
UDACITY_HEADER = "index,timestamp,width,height,frame_id,filename,angle,torque,speed,lat,long,alt"


def write_udacity_recording(
    d: Path, n: int, seed: int = 0, shuffle: bool = True
) -> dict[str, np.ndarray]:
    """``interpolated.csv`` + ``left/ center/ right/<ns>.jpg`` (640x480), rows of the three
    cameras interleaved (and shuffled: the reader must order by time). Returns per camera the
    timestamps (ns) and angles (radians) in time order."""
    rng = np.random.default_rng(seed)
    t0 = 1_479_424_215_000_000_000 + seed * 10**12
    angle = np.round(rng.uniform(-0.6, 0.6, n), 6)
    rows, truth = [], {}
    for k, cam in enumerate(("left", "center", "right")):
        stamps = t0 + np.arange(n) * 50_000_000 + k * 1_000_000
        truth[f"{cam}_ts"], truth[f"{cam}_angle"] = stamps, angle
        for i in range(n):
            write_jpeg(d / cam / f"{stamps[i]}.jpg", 640, 480, angle[i] * 50, i)
            rows.append(
                f"{stamps[i]},640,480,{cam}_camera,{cam}/{stamps[i]}.jpg,"
                f"{angle[i]},{0.1 * i:.2f},{8.0 + i * 0.1:.2f},37.4,-122.1,-10.0"
            )
    order = rng.permutation(len(rows)) if shuffle else np.arange(len(rows))
    lines = [f"{j},{rows[r]}" for j, r in enumerate(order)]
    (d / "interpolated.csv").write_text(UDACITY_HEADER + "\n" + "\n".join(lines) + "\n")
    truth["speed"] = 8.0 + np.arange(n) * 0.1
    return truth


def write_udacity_evaluation(d: Path, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """The final test set: ``CH2_final_evaluation.csv`` (frame_id,steering_angle,public) and
    ``center/<frame_id>.jpg``."""
    rng = np.random.default_rng(seed)
    ids = 1_479_425_441_182_877_835 + np.arange(n) * 50_000_000
    angle = np.round(rng.uniform(-0.4, 0.4, n), 6)
    for i in range(n):
        write_jpeg(d / "center" / f"{ids[i]}.jpg", 640, 480, angle[i] * 50, i)
    lines = [f"{ids[i]},{angle[i]},{i % 2}" for i in range(n)]
    (d / "CH2_final_evaluation.csv").write_text(
        "frame_id,steering_angle,public\n" + "\n".join(lines) + "\n"
    )
    return {"ts": ids, "angle": angle}


# --------------------------------------------------------------------------- Udacity simulator
def sim_image_name(cam: str, when: datetime) -> str:
    return f"{cam}_{when:%Y_%m_%d_%H_%M_%S}_{when.microsecond // 1000:03d}.jpg"


def write_udacity_sim(
    d: Path,
    n: int,
    header: bool = True,
    paths: str = "windows",
    gap_after: int | None = None,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """``driving_log.csv`` (center,left,right,steering,throttle,brake,speed; ``, `` separated
    as the simulator writes it) and ``IMG/`` (320x160, about 15 Hz). ``paths``: ``windows``
    (absolute ``C:\\...``), ``posix`` (absolute ``/home/...``) or ``relative`` (``IMG/...``).
    ``gap_after``: the clock jumps 30 s after that frame (recording paused)."""
    rng = np.random.default_rng(seed)
    steering = np.round(rng.uniform(-1, 1, n), 4)
    throttle = np.round(rng.uniform(0, 1, n), 4)
    speed = np.round(rng.uniform(0, 30, n), 4)
    t = datetime(2016, 12, 1, 13, 30, 48, 287000)
    names = {"center": [], "left": [], "right": []}
    for i in range(n):
        if gap_after is not None and i == gap_after + 1:
            t += timedelta(seconds=30)
        for cam in names:
            name = sim_image_name(cam, t)
            write_jpeg(d / "IMG" / name, 320, 160, steering[i] * 25, i)
            names[cam].append(name)
        t += timedelta(milliseconds=67)

    def recorded(name: str) -> str:
        if paths == "windows":
            return "C:\\Users\\driver\\Desktop\\data\\IMG\\" + name
        if paths == "posix":
            return "/home/driver/data/IMG/" + name
        return "IMG/" + name

    lines = ["center,left,right,steering,throttle,brake,speed"] if header else []
    for i in range(n):
        cams = ", ".join(recorded(names[c][i]) for c in ("center", "left", "right"))
        lines.append(f"{cams}, {steering[i]}, {throttle[i]}, 0, {speed[i]}")
    (d / "driving_log.csv").write_text("\n".join(lines) + "\n")
    return {"steering": steering, "throttle": throttle, "speed": speed, "center": names["center"]}
