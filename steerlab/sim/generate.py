"""Generate a simulated data set on disk, in steerlab's folder format.

Layout::

    out_dir/dataset.yaml                  generator, version, config, conventions
    out_dir/{train,val,test}/seq_XXXX/    one sequence each (write_sequence)
    out_dir/train/seq_XXXX_vK/            viewpoint copy K of a train sequence (if any)

Each sequence has its own road, rig and look, drawn from ``sequence_seed(config.seed, split,
index)``; splitting is by sequence. The same config gives byte-identical files (frames.csv,
calibration.yaml, dataset.yaml and the JPEGs), whatever ``workers`` is.

The data set is written into a temporary sibling folder (``.<out_dir>.tmp-<pid>-...``) and
renamed to ``out_dir`` only when complete, with its ``manifest.json`` (every file's size and
digest, ``steerlab.files.manifest``) written last, so an interrupted or failed generation never
leaves a folder that looks complete; the next generation removes the temporary folder a killed
one left, and a data set damaged since it was written fails its manifest check
(``SimSource.prepare`` generates it again).

``frames.csv`` columns: ``timestamp_s``; ``steering_deg`` (the label, see
``steerlab.sim.expert``); ``expert_deg`` (the expert's noise-free command for the frame's
state: the label without the driver's noise and rate limit, what the simulator's ceiling row
scores); ``speed_mps``; ``throttle``, ``brake`` (0..1, from the
acceleration); ``applied_steering_deg`` (label + perturbation: the command the car got);
``perturbation_deg``; ``recovery`` (0/1); ``lateral_offset_m`` (rear axle from the lane centre,
+ = right); ``heading_error_deg`` (+ = car points right of the road); ``road_curvature_1pm``
(+ = bends right); ``s_m`` (arc length); ``x_m``, ``y_m``, ``heading_deg`` (the pose, world
frame of ``steerlab.sim.road``); ``planned_offset_m`` (the expert's path from the centreline:
the lane centre, or around an obstacle), ``path_error_m`` (from that path), ``collision``
(0/1). ``calibration.yaml``'s ``sim:`` block names the sequence's scenario, weather, lane
width and obstacles.

The test split is rendered through the held-out camera when the config has one
(``SimConfig.test_hfov_deg_range`` / ``test_principal_shift_frac``).

With ``SimConfig.viewpoint_copies`` = K > 0 each train sequence also gets K copies
``seq_XXXX_v1`` .. ``seq_XXXX_vK``, rendered in the same task from shifted and yawed poses along
the same driven trajectory (``steerlab.sim.viewpoint``: the pose-dependent columns and the
label are the shifted pose's, ``applied_steering_deg`` stays the driven value; two more columns
``viewpoint_shift_m`` and ``viewpoint_yaw_deg``; ``viewpoint_copy: K`` in the ``sim:`` block).
The original sequences are byte-identical whether copies are on or off.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from steerlab.data.readers.folder import write_sequence
from steerlab.errors import DataError
from steerlab.files import atomic_dir, remove_stale_temporaries, write_manifest
from steerlab.sim.config import DEFAULT_CROP, SIM_VERSION, SimConfig
from steerlab.sim.expert import ExpertDriver
from steerlab.sim.render.renderer import Pose
from steerlab.sim.viewpoint import draw_viewpoint, viewpoint_frames
from steerlab.sim.world import STATE_COLUMNS, SimWorld, sequence_seed

DATASET_FILE = "dataset.yaml"
SPLIT_NAMES = ("train", "val", "test")


def simulate_sequence(
    config: SimConfig, seed: int, test_rig: bool = False
) -> tuple[SimWorld, dict[str, list], list[Pose]]:
    """Drive one episode with the expert (no rendering): the world, per-frame columns, poses.

    ``test_rig``: use the config's held-out test camera (if it has one)."""
    world = SimWorld(config, seed, test_rig=test_rig)
    driver = ExpertDriver(
        world.driver_rng,
        world.model,
        config.dt_s,
        noise_deg=config.steering_noise_deg,
        recoveries_per_min=config.recoveries_per_min,
        yaw_rate_deg_s_range=config.recovery_yaw_rate_deg_s_range,
        duration_s_range=config.recovery_duration_s_range,
    )
    names = [
        "timestamp_s",
        "steering_deg",
        "expert_deg",
        "speed_mps",
        "throttle",
        "brake",
        "applied_steering_deg",
        "perturbation_deg",
        "recovery",
        *STATE_COLUMNS,
    ]
    cols: dict[str, list] = {k: [] for k in names}
    poses: list[Pose] = []
    for i in range(config.frames_per_sequence):
        st = world.state
        if st.done:
            raise DataError(
                f"sequence seed {seed}: the road ended after {i} frames; lower "
                "frames_per_sequence or speed_mps_range"
            )
        expert = world.expert_steering()
        label, applied, pert, recovering = driver.act(expert, st.speed_mps)
        a = st.accel_mps2
        row = {
            "timestamp_s": i * config.dt_s,
            "steering_deg": label,
            "expert_deg": expert,
            "speed_mps": st.speed_mps,
            "throttle": min(max(0.05 + 0.01 * st.speed_mps + a / 2.5, 0.0), 1.0)
            if a > -0.3
            else 0.0,
            "brake": min(max(-a / 5.0, 0.0), 1.0) if a <= -0.3 else 0.0,
            "applied_steering_deg": applied,
            "perturbation_deg": pert,
            "recovery": int(recovering),
            **st.columns(),
        }
        for k, v in row.items():
            cols[k].append(v if isinstance(v, int) else float(v))
        poses.append(st.pose)
        world.step(applied)
    return world, cols, poses


def write_simulated_sequence(
    config: SimConfig,
    seed: int,
    seq_dir: Path,
    on_frame: Callable[[], None] | None = None,
    test_rig: bool = False,
    viewpoint_copies: int = 0,
) -> Path:
    """Simulate, render and write one sequence to ``seq_dir``; return ``seq_dir``.

    ``viewpoint_copies``: also write that many viewpoint copies of it next to it, as
    ``<seq_dir>_v1`` ... (``steerlab.sim.viewpoint``; the module docstring)."""
    world, cols, poses = simulate_sequence(config, seed, test_rig)
    renderer = world.renderer

    def images(frame_poses: list[Pose]):
        for pose in frame_poses:
            yield renderer.render(pose)
            if on_frame is not None:
                on_frame()

    rig = world.rig
    extra = {
        "mount": rig.mount_dict(),
        "sim": {
            "sequence_seed": int(seed),
            "version": SIM_VERSION,
            "hfov_deg": round(rig.hfov_deg, 6),
            "scenario": world.scenario.name,
            "weather": world.appearance.weather,
            "lane_width_m": round(world.section.lane_width_m, 6),
            "obstacles": sum(1 for o in world.obstacles if o.piece == 0),
            "held_out_camera": bool(test_rig and config.has_test_rig),
        },
    }
    write_sequence(
        seq_dir,
        images(poses),
        cols,
        rig.intrinsics,
        jpeg_quality=config.jpeg_quality,
        calibration_extra=extra,
    )
    for k in range(1, viewpoint_copies + 1):
        shifts, yaws = draw_viewpoint(
            seed, k, len(poses), config.viewpoint_shift_m_range, config.viewpoint_yaw_deg_range
        )
        copy_cols, copy_poses = viewpoint_frames(world, cols, poses, shifts, yaws)
        write_sequence(
            seq_dir.parent / f"{seq_dir.name}_v{k}",
            images(copy_poses),
            copy_cols,
            rig.intrinsics,
            jpeg_quality=config.jpeg_quality,
            calibration_extra={**extra, "sim": {**extra["sim"], "viewpoint_copy": k}},
        )
    return Path(seq_dir)


def recommended_crop(config: SimConfig) -> dict[str, int]:
    """``DEFAULT_CROP`` scaled to the config's image size."""
    sy, sx = config.height / 160.0, config.width / 320.0
    return {
        "top": int(round(DEFAULT_CROP["top"] * sy)),
        "bottom": int(round(DEFAULT_CROP["bottom"] * sy)),
        "left": int(round(DEFAULT_CROP["left"] * sx)),
        "right": int(round(DEFAULT_CROP["right"] * sx)),
    }


def _dataset_info(config: SimConfig) -> dict:
    copies = config.viewpoint_copies
    info = {
        "generator": "steerlab.sim",
        "version": SIM_VERSION,
        # ``workers`` is left out: it changes how fast, not what, so the file stays identical.
        "config": {k: v for k, v in config.to_dict().items() if k != "workers"},
        # train: sequence folders, viewpoint copies included
        "splits": {
            "train": config.n_train * (1 + copies),
            "val": config.n_val,
            "test": config.n_test,
        },
        "frames_per_sequence": config.frames_per_sequence,
        "fps": config.fps,
        "image_size": {"width": config.width, "height": config.height},
        "recommended_crop": recommended_crop(config),
        "label": (
            "steering_deg: steering-wheel angle (degrees, negative = left, positive = right) "
            "commanded by the path-following expert from the state shown in the frame (its "
            "noise-free command: expert_deg); during "
            "perturbation episodes (recovery = 1) the car was steered by "
            "applied_steering_deg = steering_deg + perturbation_deg"
        ),
    }
    if copies:
        info["label"] += (
            f"; train/seq_XXXX_v1..v{copies} are viewpoint copies of train/seq_XXXX, seen from "
            "poses shifted sideways by viewpoint_shift_m and yawed by viewpoint_yaw_deg "
            "(+ = right), labelled steering_deg + expert(shifted pose) - "
            "expert(driven pose); their applied_steering_deg is the driven one"
        )
        info["viewpoint_copies"] = {
            "copies_per_train_sequence": copies,
            "driven_train_sequences": config.n_train,
        }
    return info


def _tasks(config: SimConfig) -> list[tuple[str, int, int]]:
    counts = {"train": config.n_train, "val": config.n_val, "test": config.n_test}
    return [
        (split, i, sequence_seed(config.seed, split, i))
        for split in SPLIT_NAMES
        for i in range(counts[split])
    ]


# Worker-process state (multiprocessing).
_PROGRESS_QUEUE = None


def _init_worker(progress_queue) -> None:
    global _PROGRESS_QUEUE
    _PROGRESS_QUEUE = progress_queue
    cv2.setNumThreads(1)


def _work(args) -> str:
    config, seq_dir, seed, test_rig, copies = args
    count = [0]

    def tick():
        count[0] += 1
        if count[0] == 10:
            _PROGRESS_QUEUE.put(count[0])
            count[0] = 0

    write_simulated_sequence(config, seed, Path(seq_dir), tick, test_rig, copies)
    if count[0]:
        _PROGRESS_QUEUE.put(count[0])
    return str(seq_dir)


def generate_dataset(
    config: SimConfig,
    out_dir: Path,
    progress: bool = True,
    overwrite: bool = False,
) -> Path:
    """Generate the data set described by ``config`` into ``out_dir``; return ``out_dir``.

    ``out_dir`` must not exist unless ``overwrite`` (then it is replaced once the new data set
    is complete). ``progress`` shows a tqdm bar over frames. ``config.workers`` > 1 generates
    sequences in that many processes (forkserver or spawn: from a script, call this
    under ``if __name__ == "__main__":``).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not overwrite:
        raise DataError(f"{out_dir} already exists; delete it or pass overwrite=True")
    remove_stale_temporaries(out_dir.parent)  # what killed generations left
    with atomic_dir(out_dir, "the simulated data set") as tmp:
        tasks = [
            (
                config,
                tmp / split / f"seq_{i:04d}",
                seed,
                split == "test",
                config.viewpoint_copies if split == "train" else 0,
            )
            for split, i, seed in _tasks(config)
        ]
        total = sum(1 + t[4] for t in tasks) * config.frames_per_sequence
        for split in SPLIT_NAMES:
            (tmp / split).mkdir()
        with tqdm(total=total, unit="frame", desc="simulating", disable=not progress) as bar:
            if config.workers <= 1 or len(tasks) <= 1:
                for cfg, seq_dir, seed, test_rig, copies in tasks:
                    write_simulated_sequence(
                        cfg, seed, seq_dir, lambda: bar.update(1), test_rig, copies
                    )
            else:
                _run_pool(tasks, config.workers, bar)
        (tmp / DATASET_FILE).write_text(yaml.safe_dump(_dataset_info(config), sort_keys=False))
        write_manifest(tmp)  # last: a data set with a manifest was complete
    return out_dir


def _run_pool(tasks, workers: int, bar) -> None:
    # forkserver (POSIX) or spawn: never a plain fork of the caller, whose threads (torch,
    # tqdm's monitor, MLflow) may hold locks that a forked child would wait on forever. Both
    # re-import the caller's main module in the workers, so a script needs the usual
    # ``if __name__ == "__main__":`` guard.
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    progress_queue = ctx.Queue()
    n = min(workers, len(tasks))
    with ctx.Pool(n, initializer=_init_worker, initargs=(progress_queue,)) as pool:
        result = pool.map_async(
            _work, [(c, str(d), s, held, k) for c, d, s, held, k in tasks], chunksize=1
        )
        while True:
            try:
                bar.update(progress_queue.get(timeout=0.1))
            except queue.Empty:
                if result.ready():
                    break
        result.get()
    bar.update(bar.total - bar.n)  # late progress messages are not waited for


def read_dataset_info(root: Path) -> dict:
    """The ``dataset.yaml`` of a generated data set."""
    path = Path(root) / DATASET_FILE
    try:
        return yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: not found (not a steerlab.sim data set?)") from None


def label_statistics(steering_deg: np.ndarray) -> dict[str, float]:
    """Share of |label| < 5 deg, min, max, std (for reports)."""
    y = np.asarray(steering_deg, dtype=np.float64)
    return {
        "share_abs_lt_5": float(np.mean(np.abs(y) < 5.0)),
        "min": float(y.min()),
        "max": float(y.max()),
        "std": float(y.std()),
        "n": int(y.size),
    }
