"""Settings of the built-in driving simulator (``SimConfig``) and its recommended crop.

Units: metres, seconds, metres per second, degrees (angles in the config are degrees; the
simulator's internal headings are radians). Every ``*_range`` field is a ``(low, high)`` pair
from which one value is drawn uniformly per sequence.

Sign conventions used everywhere in ``steerlab.sim``: **positive = right**. A positive
steering-wheel angle turns right, a positive road curvature bends right, a positive lateral
offset means "to the right of", a positive heading error means the car points to the right of
the road direction.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from steerlab.errors import ConfigError, check_choice
from steerlab.sim.scenario import MIXED, SCENARIO_CHOICES, SCENARIOS

#: Version of the generator; bumped whenever the same config would produce different data.
SIM_VERSION = 4

#: Crop (Python slice bounds: rows ``top:bottom``, columns ``left:right``) of the default
#: 320x160 raw image that removes most of the sky and of the hood for the default rig ranges,
#: before the resize to the network input (200x66). Over the default ranges the horizon lies
#: on rows 42..87 (median 66) and the top of the hood on rows 102..142 (median 124); rows
#: 56:128 remove 84 % of the sky and 83 % of the hood rows (~10 sky rows remain for the median
#: rig; 18 % of rigs, those looking up the most, lose up to 14 rows of the farthest road; 30 %
#: show no hood at all in the crop). All columns are kept (320x72 -> 200x66 squeezes the width
#: 1.6x, the height 1.09x; the orientation maps carry the true angles). Valid for 320x160 only;
#: ``steerlab.sim.recommended_crop(config)`` scales it to other sizes.
DEFAULT_CROP = {"top": 56, "bottom": 128, "left": 0, "right": 320}


def _check_range(name: str, value, lo: float, hi: float, unit: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(
            f"SimConfig.{name}={value!r} is not valid: need a (low, high) pair in {unit}"
        ) from None
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
        raise ConfigError(
            f"SimConfig.{name}={value!r} is not valid: need {lo} <= low <= high <= {hi} ({unit})"
        )
    return (a, b)


def _check_shift(value) -> tuple[float, float]:
    try:
        du, dv = (float(v) for v in value)
    except (TypeError, ValueError):
        du = dv = float("nan")
    if not (math.isfinite(du) and math.isfinite(dv) and abs(du) <= 0.25 and abs(dv) <= 0.25):
        raise ConfigError(
            f"SimConfig.test_principal_shift_frac={value!r} is not valid: need a (du, dv) pair, "
            "fractions of the width and height in [-0.25, 0.25]"
        )
    return (du, dv)


def _check_number(name: str, value, lo: float, hi: float, unit: str, integer: bool = False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if integer:
        ok = ok and float(value).is_integer()
    if not ok or not (lo <= float(value) <= hi):
        kind = "an integer" if integer else "a number"
        raise ConfigError(
            f"SimConfig.{name}={value!r} is not valid: need {kind} in [{lo}, {hi}] ({unit})"
        )
    return int(value) if integer else float(value)


@dataclass(frozen=True)
class SimConfig:
    """Everything that determines a generated data set (same config => same bytes on disk).

    World
        ``scenario``: the preset of roads, lanes, speeds, obstacles, intersections and weather
        (``steerlab.sim.scenario``: rural | highway | urban | obstacles | mixed).
    Data set size
        ``seed``: master seed; each sequence's road, rig, lighting and driver are derived from
        ``(seed, split, index)``, so e.g. adding train sequences leaves val/test unchanged.
        ``n_train``/``n_val``/``n_test``: sequences per split (each its own road and camera).
        ``frames_per_sequence``: frames per sequence; ``fps``: frame rate (Hz).
    Camera (raw images, before any crop)
        ``width``/``height``: raw image size in pixels.
        ``hfov_deg_range``: horizontal field of view (degrees).
        ``principal_offset_frac``: max |cx - centre| / width and |cy - centre| / height (0.03:
        about PandoraDriving's 2.6% offset; an RGB-only model reads a shifted principal point
        as a heading error, so large offsets are for camera-shift experiments).
        ``test_hfov_deg_range`` / ``test_principal_shift_frac``: a held-out camera for the test
        split (and for ``steerlab.drive``): its FOV range, and a fixed principal-point offset
        ``(du / width, dv / height)``; None = the same cameras as train and val.
        ``mount_height_m_range``: camera height above the road (m).
        ``pitch_deg_range``: camera pitch, **positive = tilted down** (degrees).
    Vehicle and driver
        ``wheelbase_m``: bicycle-model wheelbase (m); ``steering_ratio``: steering-wheel angle /
        road-wheel angle. ``speed_mps_range``: cruise speed per sequence (m/s; None = the
        scenario's range); the car slows
        below it for curves (``lateral_accel_mps2_range``: the comfortable lateral
        acceleration a driver accepts, m/s^2). ``steering_noise_deg``: standard deviation of
        the driver's slow steering-wheel noise (degrees). ``recoveries_per_min``: mean rate of
        perturbation episodes; ``recovery_yaw_rate_deg_s_range``: peak yaw rate the
        perturbation adds (deg/s); ``recovery_duration_s_range``: its length (s).
    Viewpoint augmentation (``steerlab.sim.viewpoint``)
        ``viewpoint_copies``: extra copies of each train sequence (never val/test) rendered from
        laterally shifted and yawed camera poses along the driven trajectory, each frame
        labelled with the expert's command from its pose; 0 = off (0..10).
        ``viewpoint_shift_m_range``: |sideways shift| of the pose (metres, sign drawn at
        random); ``viewpoint_yaw_deg_range``: |yaw| of the pose (degrees, independent sign).
    Output
        ``jpeg_quality``: 1..100; ``workers``: processes generating sequences in parallel.
    """

    scenario: str = "rural"
    seed: int = 0
    n_train: int = 100
    n_val: int = 20
    n_test: int = 20
    frames_per_sequence: int = 80
    fps: float = 10.0
    width: int = 320
    height: int = 160
    hfov_deg_range: tuple[float, float] = (50.0, 80.0)
    principal_offset_frac: float = 0.03
    test_hfov_deg_range: tuple[float, float] | None = None
    test_principal_shift_frac: tuple[float, float] | None = None
    mount_height_m_range: tuple[float, float] = (1.2, 1.7)
    pitch_deg_range: tuple[float, float] = (1.0, 5.0)
    wheelbase_m: float = 2.7
    steering_ratio: float = 15.0
    speed_mps_range: tuple[float, float] | None = None
    lateral_accel_mps2_range: tuple[float, float] = (2.0, 3.5)
    steering_noise_deg: float = 0.8
    recoveries_per_min: float = 2.0
    recovery_yaw_rate_deg_s_range: tuple[float, float] = (8.0, 20.0)
    recovery_duration_s_range: tuple[float, float] = (0.8, 2.0)
    viewpoint_copies: int = 0
    viewpoint_shift_m_range: tuple[float, float] = (0.2, 1.0)
    viewpoint_yaw_deg_range: tuple[float, float] = (0.0, 5.0)
    jpeg_quality: int = 95
    workers: int = 2

    def __post_init__(self) -> None:
        """Check every field and normalise it (ints, floats, ``(low, high)`` float pairs), topic
        by topic; the first invalid field raises ``ConfigError``."""
        check_choice("SimConfig.scenario", self.scenario, SCENARIO_CHOICES)
        self._check_held_out_camera()
        self._check_size()
        self._check_camera()
        self._check_vehicle()
        self._check_driver()
        self._check_viewpoint()
        self._set_number("jpeg_quality", 1, 100, "JPEG quality", integer=True)
        self._set_number("workers", 1, 256, "processes", integer=True)

    def _set_number(self, name: str, lo: float, hi: float, unit: str, integer: bool = False):
        """Check the number field ``name`` (``_check_number``) and store its normalised value."""
        value = _check_number(name, getattr(self, name), lo, hi, unit, integer)
        object.__setattr__(self, name, value)

    def _set_range(self, name: str, lo: float, hi: float, unit: str, optional: bool = False):
        """Check the ``(low, high)`` field ``name`` (``_check_range``; an ``optional`` one may be
        None) and store it as a float pair."""
        value = getattr(self, name)
        if not (optional and value is None):
            object.__setattr__(self, name, _check_range(name, value, lo, hi, unit))

    def _check_held_out_camera(self) -> None:
        """``test_hfov_deg_range`` and ``test_principal_shift_frac`` (both optional)."""
        self._set_range("test_hfov_deg_range", 20, 120, "degrees", optional=True)
        if self.test_principal_shift_frac is not None:
            shift = _check_shift(self.test_principal_shift_frac)
            object.__setattr__(self, "test_principal_shift_frac", shift)

    def _check_size(self) -> None:
        """The seed, the sequences per split (at least one in all), frames and frame rate."""
        self._set_number("seed", 0, 2**63 - 1, "integer", integer=True)
        for name in ("n_train", "n_val", "n_test"):
            self._set_number(name, 0, 100_000, "sequences", integer=True)
        if self.n_train + self.n_val + self.n_test < 1:
            raise ConfigError(
                "SimConfig.n_train + n_val + n_test must be at least 1 (got 0 sequences)"
            )
        self._set_number("frames_per_sequence", 1, 1_000_000, "frames", integer=True)
        self._set_number("fps", 1.0, 100.0, "Hz")

    def _check_camera(self) -> None:
        """Image size, field of view, principal point, mount height and pitch."""
        self._set_number("width", 32, 4096, "pixels", integer=True)
        self._set_number("height", 16, 4096, "pixels", integer=True)
        self._set_range("hfov_deg_range", 20, 120, "degrees")
        self._set_number("principal_offset_frac", 0.0, 0.25, "fraction of the image size")
        self._set_range("mount_height_m_range", 0.5, 3.0, "metres")
        self._set_range("pitch_deg_range", -5, 15, "degrees, positive = down")

    def _check_vehicle(self) -> None:
        """Wheelbase, steering ratio, cruise speeds (optional) and comfortable lateral
        acceleration."""
        self._set_number("wheelbase_m", 1.0, 6.0, "metres")
        self._set_number("steering_ratio", 5.0, 30.0, "wheel/road-wheel")
        self._set_range("speed_mps_range", 1.0, 40.0, "m/s", optional=True)
        self._set_range("lateral_accel_mps2_range", 0.5, 8.0, "m/s^2")

    def _check_driver(self) -> None:
        """The expert's steering noise and its perturbation (recovery) episodes."""
        self._set_number("steering_noise_deg", 0.0, 20.0, "degrees")
        self._set_number("recoveries_per_min", 0.0, 60.0, "per minute")
        self._set_range("recovery_yaw_rate_deg_s_range", 0.0, 45.0, "deg/s")
        self._set_range("recovery_duration_s_range", 0.1, 10.0, "seconds")

    def _check_viewpoint(self) -> None:
        """The viewpoint augmentation: copies, |shift| and |yaw| ranges."""
        self._set_number("viewpoint_copies", 0, 10, "copies per train sequence", integer=True)
        self._set_range("viewpoint_shift_m_range", 0.0, 3.0, "metres, |shift|")
        self._set_range("viewpoint_yaw_deg_range", 0.0, 20.0, "degrees, |yaw|")

    @classmethod
    def smoke(cls, **overrides) -> SimConfig:
        """A tiny data set for tests: 3/1/1 sequences x 40 frames, made in this process (a few
        seconds to generate)."""
        values = {"n_train": 3, "n_val": 1, "n_test": 1, "frames_per_sequence": 40, "workers": 1}
        values.update(overrides)
        return cls(**values)

    @property
    def dt_s(self) -> float:
        """Time between frames (s)."""
        return 1.0 / self.fps

    @property
    def has_test_rig(self) -> bool:
        """Whether the test split (and driving) uses a held-out camera."""
        return self.test_hfov_deg_range is not None or self.test_principal_shift_frac is not None

    def top_speed_mps(self) -> float:
        """The highest cruise speed any sequence may draw (m/s)."""
        if self.speed_mps_range is not None:
            return self.speed_mps_range[1]
        names = MIXED if self.scenario == "mixed" else (self.scenario,)
        return max(SCENARIOS[n].speed_mps_range[1] for n in names)

    def road_length_m(self) -> float:
        """Road length that covers a whole sequence at top speed plus the visible distance."""
        drive = self.frames_per_sequence * self.dt_s * self.top_speed_mps() * 1.1
        return drive + 400.0

    def to_dict(self) -> dict:
        """The fields as plain values (tuples as lists).

        The ``viewpoint_*`` fields are left out while all three are at their defaults (off):
        they came later and change nothing then, so a data set's identity (its
        ``dataset.yaml`` and the cache folder's hash) stays what it was before them.
        ``from_dict`` restores the defaults, so the round trip is exact.
        """
        out = asdict(self)
        for f in fields(self):
            if isinstance(out[f.name], tuple):
                out[f.name] = [float(v) for v in out[f.name]]
        if all(getattr(self, name) == _DEFAULTS[name] for name in VIEWPOINT_FIELDS):
            for name in VIEWPOINT_FIELDS:
                del out[name]
        return out

    @classmethod
    def from_dict(cls, data: dict) -> SimConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            valid = ", ".join(sorted(known))
            raise ConfigError(f"unknown SimConfig option(s) {', '.join(unknown)}; valid: {valid}")
        values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()}
        return cls(**values)


#: The viewpoint-augmentation fields (see ``SimConfig.to_dict``).
VIEWPOINT_FIELDS = ("viewpoint_copies", "viewpoint_shift_m_range", "viewpoint_yaw_deg_range")
_DEFAULTS = {f.name: f.default for f in fields(SimConfig)}
