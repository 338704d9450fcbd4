"""THE frame contract: everything a camera frame goes through between the camera and the network.

``FrameContract`` is built once where the data is read (``data.datamodule.SteeringDataModule``:
it knows the raw frames' size), stored in the checkpoint (``to_dict``: plain values, as
``torch.load(weights_only=True)`` reads them back; ``runs.checkpoints``), and used unchanged by
the test, the closed loop, predict, export and the logged MLflow model. A use on another camera
gets a NEW contract (``with_crop``, ``with_raw_size``), never an edited dict.

Fields
------
* ``crop``: the rows and columns of the raw frame kept (``data.camera.Crop``). With a
  ``raw_size`` it is resolved to absolute pixels of that size (0 <= top < bottom <= height,
  0 <= left < right <= width); without one (frames of several sizes, an older checkpoint) it is
  kept as given, negative values counting from the end as in ``dataset.crop``.
* ``height`` x ``width``: the network input, pixels.
* ``raw_size``: ``(width, height)`` of the raw frames the crop was given for; None: unknown (the
  crop is then checked against each frame).
* ``color``: the channel order of the frames handed over and of the network input: ``RGB``
  (OpenCV's BGR is converted at the camera's edge: the frame sources, the cache's decoder).
* ``interpolation``: the resize (``area`` | ``linear``, ``data.cache.INTERPOLATIONS``).
* ``orientation_norm``: how the orientation maps (radians) are scaled for the network
  (``scale`` | ``minmax``, ``data.camera.normalise_orientation_maps``).
* ``dataset``, ``sim``: the data set whose frames defined the contract, and for the simulator
  its config (the camera that rendered them; the closed loop drives with it).
* ``canonical``: None (``camera=native``: the crop and the resize above) or the
  ``data.canonical.CanonicalCamera`` every frame is warped into (``camera=canonical``): the
  crop is then unused, each camera's frames go through its ``CameraWarp`` (``warp``: from its
  calibration and mount), and the orientation maps are the canonical camera's, the same for
  every frame. Frames of any size are accepted, each with its own camera's warp.

Crops are parsed in one place (``parse_crop``: the ``dataset.crop`` / ``crop=`` mapping) and
checked against the frame in one place (``crop_bounds``): inside it and non-empty, else one
``ConfigError`` line naming ``crop`` and the frame size.

    contract = FrameContract(Crop(top=56, bottom=128), 66, 200, raw_size=(320, 160))
    chw = contract.prepare(rgb)                    # (3, 66, 200) uint8 RGB network input
    maps = contract.normalise_maps(contract.maps_rad(intrinsics))
"""

from __future__ import annotations

import copy
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace

import numpy as np

from steerlab.data.cache import INTERPOLATIONS, crop_resize_bgr
from steerlab.data.camera import (
    ORIENTATION_NORMS,
    Crop,
    Intrinsics,
    network_orientation_maps,
    normalise_orientation_maps,
    orientation_maps,
)
from steerlab.data.canonical import CameraWarp, CanonicalCamera, Mount
from steerlab.data.sequence import Sequence
from steerlab.errors import ConfigError, DataError, check_choice, key_scope

CROP_KEYS = ("top", "bottom", "left", "right")
COLOR_ORDERS = ("RGB",)


def size_text(size: tuple[int, int]) -> str:
    """``(width, height)`` as ``WxH``."""
    return f"{size[0]}x{size[1]}"


def format_crop(crop: Crop) -> str:
    """``crop`` as the option is written: ``{top:56,bottom:128,left:null,right:null}``."""
    values = {k: getattr(crop, k) for k in CROP_KEYS}
    inner = ",".join(f"{k}:{'null' if v is None else v}" for k, v in values.items())
    return "{" + inner + "}"


def parse_crop(value: object, option: str = "crop", from_end: bool = True) -> Crop | None:
    """The ``crop`` option (None, a ``Crop``, or a mapping of ``top``/``bottom``/``left``/
    ``right`` to integers or null) as a ``Crop``, or a ``ConfigError`` naming ``option``.
    ``from_end``: negative values count from the bottom/right edge (``dataset.crop``: Python
    slices); False: refused (``steerlab.predict``'s ``crop=``, in the source's raw pixels)."""
    if value is None:
        return None
    if isinstance(value, Crop):
        items = {k: getattr(value, k) for k in CROP_KEYS}
    elif isinstance(value, Mapping):
        items = dict(value.items())
    else:
        raise ConfigError(
            f"{option}={value!r} is not valid; give {{top, bottom, left, right}} in raw pixels "
            "(integers or null), e.g. {top:56,bottom:128}",
            option,
        )
    unknown = sorted(str(k) for k in items if k not in CROP_KEYS)
    if unknown:
        raise ConfigError(
            f"{option} has unknown keys {unknown}; valid: {', '.join(CROP_KEYS)}", option
        )
    for key, v in items.items():
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer))):
            raise ConfigError(
                f"{option}.{key}={v!r} is not valid: raw pixels, an integer or null", option
            )
        if not from_end and v is not None and v < 0:
            raise ConfigError(
                f"{option}.{key}={v} is negative: {option} is in the source's raw pixels, "
                "counted from 0 at the top-left corner",
                option,
            )
    return Crop(**{k: None if v is None else int(v) for k, v in items.items()})


def crop_bounds(
    crop: Crop, size: tuple[int, int], option: str = "crop", from_end: bool = True
) -> tuple[int, int, int, int]:
    """``(top, bottom, left, right)`` in absolute pixels of ``crop`` in a frame of ``size``
    (``(width, height)``); None is the edge, a negative value counts from the end when
    ``from_end`` (else it is refused). A value outside the frame, or a crop that keeps no
    pixels, is a ``ConfigError`` naming ``option`` and the frame size."""
    width, height = int(size[0]), int(size[1])
    limits = {"top": (height, 0), "bottom": (height, height), "left": (width, 0)}
    limits["right"] = (width, width)
    out = {}
    for key in CROP_KEYS:
        value, (extent, edge) = getattr(crop, key), limits[key]
        axis = "rows" if key in ("top", "bottom") else "cols"
        if value is None:
            out[key] = edge
        elif value < 0 and not from_end:
            raise _outside(crop, size, option, f"{key}={value} is negative")
        elif value < -extent or value > extent:
            raise _outside(crop, size, option, f"{key}={value} is outside its {axis} 0..{extent}")
        else:
            out[key] = value + extent if value < 0 else value
    if out["bottom"] <= out["top"] or out["right"] <= out["left"]:
        kept = f"rows {out['top']}:{out['bottom']}, cols {out['left']}:{out['right']}"
        raise _outside(crop, size, option, f"it keeps no pixels ({kept})")
    return out["top"], out["bottom"], out["left"], out["right"]


def _outside(crop: Crop, size: tuple[int, int], option: str, why: str) -> ConfigError:
    return ConfigError(
        f"{option}={format_crop(crop)} does not fit a {size_text(size)} frame: {why}", option
    )


@dataclass(frozen=True)
class FrameContract:
    """How a raw camera frame becomes the network's input (module docstring)."""

    crop: Crop = field(default_factory=Crop)
    height: int = 66
    width: int = 200
    raw_size: tuple[int, int] | None = None
    color: str = "RGB"
    interpolation: str = "area"
    orientation_norm: str = "scale"
    dataset: str | None = None
    sim: Mapping | None = field(default=None, hash=False)
    canonical: CanonicalCamera | None = None

    def __post_init__(self) -> None:
        for name in ("height", "width"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ConfigError(f"{name}={value!r} must be an integer >= 1 (pixels)", name)
            object.__setattr__(self, name, int(value))
        check_choice("color", self.color, COLOR_ORDERS)
        check_choice("interpolation", self.interpolation, INTERPOLATIONS)
        check_choice("orientation_norm", self.orientation_norm, ORIENTATION_NORMS)
        if self.sim is not None:  # plain JSON values: what the checkpoint and MLflow store
            object.__setattr__(self, "sim", json.loads(json.dumps(dict(self.sim))))
        if isinstance(self.canonical, Mapping):
            object.__setattr__(self, "canonical", CanonicalCamera.from_dict(self.canonical))
        elif self.canonical is not None and not isinstance(self.canonical, CanonicalCamera):
            raise ConfigError(f"canonical={self.canonical!r}: a CanonicalCamera or None", "camera")
        crop = parse_crop(self.crop) or Crop()
        if self.raw_size is not None:
            size = _checked_size(self.raw_size)
            object.__setattr__(self, "raw_size", size)
            crop = Crop(*crop_bounds(crop, size))  # Crop's fields: top, bottom, left, right
        object.__setattr__(self, "crop", crop)

    # ------------------------------------------------------------------ stored form
    def to_dict(self) -> dict:
        """Plain values (a checkpoint's ``preprocess``, the MLflow model's metadata)."""
        return {
            "crop": {k: getattr(self.crop, k) for k in CROP_KEYS},
            "height": self.height,
            "width": self.width,
            "raw_size": None if self.raw_size is None else list(self.raw_size),
            "color": self.color,
            "interpolation": self.interpolation,
            "orientation_norm": self.orientation_norm,
            "dataset": self.dataset,
            "sim": copy.deepcopy(self.sim),
            "canonical": None if self.canonical is None else self.canonical.to_dict(),
        }

    @classmethod
    def from_dict(
        cls, stored: Mapping | None, input_size: tuple[int, int] | None = None
    ) -> FrameContract:
        """The contract of ``to_dict``'s form. A checkpoint written before some fields were
        stored gets their defaults: ``height``/``width`` from ``input_size`` (the network's,
        ``(height, width)``), ``color`` RGB, ``raw_size`` from its simulator config's size when
        trained on the simulator, else None (unknown). Errors name ``preprocess.<field>``."""
        stored = dict(stored or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(stored) - known)
        with key_scope("preprocess"):
            if unknown:
                valid = ", ".join(sorted(known))
                raise ConfigError(f"preprocess has unknown keys {unknown}; valid: {valid}")
            h, w = input_size or (66, 200)
            sim = stored.get("sim")
            raw = stored.get("raw_size")
            if not raw and stored.get("dataset") == "sim" and isinstance(sim, Mapping):
                raw = (sim["width"], sim["height"]) if {"width", "height"} <= set(sim) else None
            return cls(
                crop=parse_crop(stored.get("crop"), "crop") or Crop(),
                height=stored.get("height") or h,
                width=stored.get("width") or w,
                raw_size=tuple(raw) if raw else None,
                color=stored.get("color") or "RGB",
                interpolation=stored.get("interpolation") or "area",
                orientation_norm=stored.get("orientation_norm") or "scale",
                dataset=stored.get("dataset"),
                sim=sim,
                canonical=stored.get("canonical"),
            )

    def for_sequences(self, sequences: Iterable[Sequence]) -> FrameContract:
        """This contract with the crop of a data set's ``sequences`` (checked against each
        one's raw frames) and their raw size when they share one. Errors name ``crop``."""
        sequences = list(sequences)
        sizes = {(s.intrinsics.width, s.intrinsics.height) for s in sequences}
        if self.canonical is not None:  # the warp decides what the network sees: no crop
            raw = next(iter(sizes)) if len(sizes) == 1 else None
            return replace(self, crop=Crop(), raw_size=raw)
        crops = {s.crop for s in sequences}
        if len(crops) != 1:
            found = ", ".join(sorted(format_crop(c) for c in crops)) or "none: no sequences"
            raise DataError(f"the sequences must share one crop (found {found})")
        (crop,) = crops
        for size in sorted(sizes):
            crop_bounds(crop, size)
        raw = next(iter(sizes)) if len(sizes) == 1 else None
        return replace(self, crop=crop, raw_size=raw)

    # ------------------------------------------------------------------ other cameras
    def with_crop(self, crop: Crop, raw_size: tuple[int, int] | None = None) -> FrameContract:
        """This contract with another camera's crop, in absolute pixels of its frames of
        ``raw_size`` (None: checked against each frame); negative values are refused."""
        crop = parse_crop(crop, "crop") or Crop()
        if raw_size is not None:
            crop_bounds(crop, _checked_size(raw_size), from_end=False)
        else:  # the size comes with the frames; a negative value is refused now
            parse_crop(crop, "crop", from_end=False)
        return replace(self, crop=crop, raw_size=raw_size)

    def with_raw_size(self, raw_size: tuple[int, int] | None) -> FrameContract:
        """This contract's crop for frames of ``raw_size`` (checked to fit them)."""
        return replace(self, raw_size=raw_size)

    # ------------------------------------------------------------------ use
    @property
    def interpolation_flag(self) -> int:
        """The OpenCV flag of ``interpolation``."""
        return INTERPOLATIONS[self.interpolation]

    def bounds(self, size: tuple[int, int] | None = None) -> tuple[int, int, int, int]:
        """``(top, bottom, left, right)`` of the crop in a frame of ``size`` (default
        ``raw_size``); ``ConfigError`` naming ``crop`` when it does not fit."""
        size = size or self.raw_size
        if size is None:
            raise DataError("the frame size is unknown: give the size of the frames")
        return crop_bounds(self.crop, size)

    def crop_text(self, size: tuple[int, int] | None = None) -> str:
        """The crop as ``rows a:b, cols c:d``, absolute in frames of ``size`` (default
        ``raw_size``) when known."""
        size = size or self.raw_size
        if size is None:
            rows = f"{_bound(self.crop.top)}:{_bound(self.crop.bottom)}"
            return f"rows {rows}, cols {_bound(self.crop.left)}:{_bound(self.crop.right)}"
        top, bottom, left, right = self.bounds(size)
        return f"rows {top}:{bottom}, cols {left}:{right}"

    def check_frame(self, width: int, height: int) -> None:
        """A ``DataError`` naming both sizes unless frames of ``width`` x ``height`` are the
        ones the crop is for; without ``raw_size``, the crop must fit them (``ConfigError``).
        Under ``canonical`` each camera's warp checks its own frames instead."""
        if self.canonical is not None:
            return
        if self.raw_size is None:
            crop_bounds(self.crop, (width, height))
        elif (width, height) != self.raw_size:
            raise DataError(
                f"a {width}x{height} frame, but the crop ({self.crop_text()}) is for "
                f"{size_text(self.raw_size)} frames"
            )

    @property
    def camera_mode(self) -> str:
        """``native`` (crop and resize) or ``canonical`` (the warp): the ``camera`` option."""
        return "native" if self.canonical is None else "canonical"

    def warp(
        self,
        camera: Intrinsics,
        distortion: np.ndarray | None = None,
        mount: Mount | None = None,
        name: str = "the camera",
    ) -> CameraWarp:
        """The ``CameraWarp`` of ``camera``'s raw frames into the canonical camera (level
        where ``mount`` is None); ``DataError`` naming ``name`` when it cannot cover it."""
        if self.canonical is None:
            raise DataError("this frame contract is camera=native: it has no canonical warp")
        return CameraWarp.build(
            camera, distortion, mount or Mount(), self.canonical, self.width, self.height, name
        )

    def prepare(self, rgb: np.ndarray, warp: CameraWarp | None = None) -> np.ndarray:
        """The (3, H, W) uint8 RGB network input of one raw (H, W, 3) uint8 RGB frame: the crop
        and the resize exactly as the frame cache prepares training frames (under
        ``canonical``: the camera's ``warp``, as the cache warps them)."""
        if self.canonical is not None:
            return np.ascontiguousarray(self._warp_of(warp).apply(rgb).transpose(2, 0, 1))
        self.check_frame(rgb.shape[1], rgb.shape[0])
        # crop_resize_bgr swaps BGR -> RGB; given RGB it returns BGR, swapped back here on the
        # small output (the resize treats channels alike: the same pixels, no full-frame copy)
        bgr_chw = crop_resize_bgr(rgb, self.crop, self.height, self.width, self.interpolation_flag)
        return np.ascontiguousarray(bgr_chw[::-1])

    def prepare_bgr(self, bgr: np.ndarray, warp: CameraWarp | None = None) -> np.ndarray:
        """``prepare`` of an OpenCV BGR frame (a decoded JPEG)."""
        if self.canonical is not None:
            return self._warp_of(warp).network_input(bgr)
        self.check_frame(bgr.shape[1], bgr.shape[0])
        return crop_resize_bgr(bgr, self.crop, self.height, self.width, self.interpolation_flag)

    def _warp_of(self, warp: CameraWarp | None) -> CameraWarp:
        if warp is None:
            raise DataError(
                "camera=canonical: a frame needs its camera's warp (its calibration); give "
                "the camera (set_camera, calibration=FILE)"
            )
        return warp

    def network_intrinsics(self, camera: Intrinsics) -> Intrinsics:
        """``camera`` (its raw frames) as the network sees it: cropped, resized (under
        ``canonical``: the canonical camera, whatever ``camera`` is)."""
        if self.canonical is not None:
            return self.canonical.intrinsics(self.width, self.height)
        self._check_camera(camera)
        return self.crop.apply_to(camera).resize(self.width, self.height)

    def maps_rad(self, camera: Intrinsics, distortion: np.ndarray | None = None) -> np.ndarray:
        """(2, H, W) orientation maps, radians, of the network's pixels on ``camera`` (under
        ``canonical``: the canonical camera's, the same for every camera)."""
        if self.canonical is not None:
            return orientation_maps(self.canonical.intrinsics(self.width, self.height))
        self._check_camera(camera)
        return network_orientation_maps(camera, self.crop, self.height, self.width, distortion)

    def normalise_maps(self, maps_rad: np.ndarray) -> np.ndarray:
        """Orientation maps (radians) scaled for the network (``orientation_norm``)."""
        return normalise_orientation_maps(maps_rad, self.orientation_norm)

    def _check_camera(self, camera: Intrinsics) -> None:
        size = (camera.width, camera.height)
        if self.raw_size is not None and size != self.raw_size:
            raise DataError(
                f"the camera's intrinsics are for {size_text(size)} frames but the crop "
                f"({self.crop_text()}) is for {size_text(self.raw_size)} frames"
            )
        crop_bounds(self.crop, size)


def _bound(value: int | None) -> str:
    return "" if value is None else str(value)


def _checked_size(size: object) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in size)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ConfigError(f"raw_size={size!r} must be [width, height]", "raw_size") from None
    if width < 1 or height < 1:
        raise ConfigError(f"raw_size={size!r} must be positive pixels", "raw_size")
    return width, height
