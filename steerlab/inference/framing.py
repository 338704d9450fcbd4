"""Which crop the frames of a recording get, at which size: the rules of ``steerlab.predict``'s
``crop=``, ``rescale=`` and ``calibration=`` (``plan_framing``, ``Framing.check_source``).

Two sizes meet. The checkpoint's crop is in raw pixels of its training frames: the training
size T (``preprocess["raw_size"]``; for older checkpoints ``runs.checkpoints.raw_size_of``: the
simulator config's size, else unknown). The calibration describes the camera that recorded the
source: its size C is the size of the source's frames.

* Neither ``crop`` nor ``rescale``: the checkpoint's crop applies to the frames as they are, so
  they must be T (and C, with a calibration); another size is refused, both sizes named.
  T unknown: the crop is applied unchecked (a warning); a calibration still fixes the size.
* ``crop={top, bottom, left, right}``: the crop for this camera in its raw pixels (as
  ``dataset.crop``), for frames of any size it fits (C with a calibration).
* ``rescale=true``: frames are resized (``cv2.INTER_AREA``) to T, then cropped as in training;
  a calibration is resized with them (``Intrinsics.resize``; distortion coefficients hold at
  any scale). The source and the calibration need T's aspect ratio (within
  ``ASPECT_TOLERANCE``). T unknown: frames are resized to C (the crop taken to be in the
  calibration's pixels, a warning); neither known: refused.
* ``crop`` with ``rescale``: refused (the one is in the source's pixels, the other makes the
  frames the training size for the checkpoint's crop).

The orientation maps are computed for the crop used on the camera at the size it is applied to,
and the overlay outlines that crop.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, replace

from steerlab.data.camera import Crop, Intrinsics
from steerlab.errors import ConfigError, DataError
from steerlab.inference.streaming import FramePrep, size_text

log = logging.getLogger("steerlab.predict")

#: Largest relative difference of width/height accepted when ``rescale`` resizes frames.
ASPECT_TOLERANCE = 0.01
CROP_KEYS = ("top", "bottom", "left", "right")
CROP_HINT = "crop={top:T,bottom:B,left:L,right:R} (this camera's raw pixels)"


def parse_crop(value: object) -> Crop | None:
    """The ``crop`` option (None, or a mapping of ``top``/``bottom``/``left``/``right`` to
    integers or null, as ``dataset.crop``) as a ``Crop``, or ``ConfigError`` naming it."""
    if value is None:
        return None
    hint = (
        "give {top, bottom, left, right} in the source's raw pixels (integers or null, as "
        "dataset.crop), e.g. crop={top:252,bottom:576}"
    )
    if not isinstance(value, Mapping):
        raise ConfigError(f"crop={value!r} is not valid; {hint}")
    items = dict(value.items())
    unknown = [k for k in items if k not in CROP_KEYS]
    if unknown:
        raise ConfigError(f"crop: unknown key {unknown[0]!r}; {hint}")
    for key, v in items.items():
        if v is not None and (isinstance(v, bool) or not isinstance(v, int)):
            raise ConfigError(f"crop.{key}={v!r} is not valid; {hint}")
    return Crop(**items)


def _aspect_differs(a: tuple[int, int], b: tuple[int, int]) -> bool:
    return abs((a[0] / a[1]) / (b[0] / b[1]) - 1.0) > ASPECT_TOLERANCE


def _with_aspect(size: tuple[int, int]) -> str:
    return f"{size_text(size)} (aspect {size[0] / size[1]:.3f})"


@dataclass(frozen=True)
class Framing:
    """The plan for one camera: ``prep`` (its ``crop`` the crop used, its ``raw_size`` the size
    of the frames it is applied to, None: unchecked), ``camera`` (the calibration at that size,
    None without one), ``resize_to`` (rescale: frames resized to this size first)."""

    prep: FramePrep
    camera: Intrinsics | None
    resize_to: tuple[int, int] | None
    calibration_size: tuple[int, int] | None
    calibration_name: str
    training_size: tuple[int, int] | None
    user_crop: bool

    def check_source(self, width: int, height: int, source: str = "<frames>") -> bool:
        """Accept frames of ``width`` x ``height`` (the rules of the module docstring) or raise
        ``ConfigError`` naming both sizes; returns whether they must be resized."""
        size = (width, height)
        if self.resize_to is not None:
            if size == self.resize_to:
                return False
            if _aspect_differs(size, self.resize_to):
                raise ConfigError(
                    f"source={source} is {_with_aspect(size)} but {self._target_text()} "
                    f"{_with_aspect(self.resize_to)}; rescale=true needs the same aspect ratio "
                    f"(within {ASPECT_TOLERANCE:.0%}): {self._other_camera_hint()}"
                )
            return True
        cal = self.calibration_size
        if cal is not None and size != cal:
            advice = (
                "give that camera's calibration (crop= is in its pixels)"
                if self.user_crop
                else f"pass rescale=true to resize frames to {size_text(self._rescale_size())} "
                "(same aspect ratio required) or give that camera's calibration"
            )
            raise ConfigError(
                f"source={source} is {size_text(size)} but calibration={self.calibration_name} "
                f"is for {size_text(cal)}; {advice}"
            )
        raw = self.prep.raw_size
        if raw is not None and size != raw:
            raise ConfigError(
                f"source={source} is {size_text(size)} but the checkpoint's crop "
                f"({self.prep.crop_text()}) is for {size_text(raw)} frames (its training frames); "
                f"give {CROP_HINT} or rescale=true to resize frames to {size_text(raw)} (same "
                "aspect ratio)"
            )
        if self.user_crop:
            try:
                self.prep.crop.bounds(height, width)
            except DataError as exc:
                raise ConfigError(f"crop: {exc} (source={source})") from None
        return False

    def crop_box(self, width: int, height: int) -> tuple[int, int, int, int]:
        """(top, bottom, left, right) of the crop used in a frame of ``width`` x ``height``
        (after the resize of ``rescale``)."""
        return self.prep.crop.bounds(height, width)

    def _rescale_size(self) -> tuple[int, int]:
        return self.training_size or self.calibration_size  # type: ignore[return-value]

    def _target_text(self) -> str:
        if self.training_size is not None:
            return "the checkpoint's training frames were"
        return f"calibration={self.calibration_name} is for"

    def _other_camera_hint(self) -> str:
        if self.training_size is not None:
            return f"give {CROP_HINT} instead"
        return "give that camera's calibration"


def plan_framing(
    prep: FramePrep,
    calibration: Intrinsics | None = None,
    crop: Crop | None = None,
    rescale: bool = False,
    calibration_name: str = "<calibration>",
) -> Framing:
    """The ``Framing`` of a checkpoint's ``prep`` (``jpeg_quality`` as the caller wants) for
    a camera: the rules of the module docstring. Raises ``ConfigError`` for a combination they
    refuse; logs a warning where a size check is impossible."""
    trained = prep.raw_size
    cal = None if calibration is None else (calibration.width, calibration.height)
    plan = {
        "calibration_size": cal,
        "calibration_name": calibration_name,
        "training_size": trained,
        "user_crop": crop is not None,
    }
    if crop is not None and rescale:
        raise ConfigError(
            "crop= and rescale=true exclude each other: crop= is the crop in the source's own "
            "pixels, rescale=true resizes frames to the training frames' size for the "
            "checkpoint's crop; give one of them"
        )
    if crop is not None:
        used = replace(prep, crop=crop, raw_size=cal)
        if calibration is not None:
            _check_fits(used, cal, f"crop: the crop does not fit calibration={calibration_name}")
        return Framing(used, calibration, None, **plan)
    if rescale:
        target = trained or cal
        if target is None:
            raise ConfigError(
                "rescale=true needs calibration=FILE or a checkpoint that records its training "
                "frames' size (preprocess.raw_size): the size to resize frames to"
            )
        if trained is None:
            log.warning(
                "predict: the checkpoint does not record the raw frame size its crop (%s) was "
                "given for (preprocess.raw_size; an older checkpoint): rescale=true resizes "
                "frames to the calibration's %s, taking the crop to be in its pixels",
                prep.crop_text(),
                size_text(target),
            )
        camera = calibration
        if calibration is not None and cal != target:
            if _aspect_differs(cal, target):
                raise ConfigError(
                    f"calibration={calibration_name} is for {_with_aspect(cal)} but the "
                    f"checkpoint's training frames were {_with_aspect(target)}; rescale=true "
                    f"needs the same aspect ratio (within {ASPECT_TOLERANCE:.0%}): give "
                    f"{CROP_HINT} instead"
                )
            camera = calibration.resize(*target)
        used = replace(prep, raw_size=target)
        _check_fits(used, target, "the checkpoint's crop does not fit the rescaled frames")
        return Framing(used, camera, target, **plan)
    if trained is not None and cal is not None and cal != trained:
        raise ConfigError(
            f"calibration={calibration_name} is for {size_text(cal)} frames but the "
            f"checkpoint's crop ({prep.crop_text()}) is for {size_text(trained)} frames (its "
            f"training frames); give {CROP_HINT} or rescale=true to resize frames to "
            f"{size_text(trained)} (same aspect ratio)"
        )
    if trained is None:
        log.warning(
            "predict: the checkpoint does not record the raw frame size its crop (%s) was given "
            "for (preprocess.raw_size; an older checkpoint): the crop is applied to the frames "
            "as they are, unchecked%s",
            prep.crop_text(),
            "" if cal is None else f" (they must have the calibration's {size_text(cal)})",
        )
    used = replace(prep, raw_size=trained or cal)
    if calibration is not None:
        _check_fits(
            used,
            cal,
            f"calibration={calibration_name}: the checkpoint's crop does not fit its "
            f"{size_text(cal)} image",
        )
    return Framing(used, calibration, None, **plan)


def _check_fits(prep: FramePrep, size: tuple[int, int], what: str) -> None:
    try:
        prep.crop.bounds(size[1], size[0])
    except DataError as exc:
        raise ConfigError(f"{what} ({exc})") from None
