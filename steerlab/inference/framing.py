"""Which crop the frames of a recording get, at which size: the rules of ``steerlab.predict``'s
``crop=``, ``rescale=`` and ``calibration=`` (``plan_framing``, ``Framing.check_source``).

Two sizes meet. The checkpoint's crop is in raw pixels of its training frames: the training
size T (its ``FrameContract.raw_size``; for older checkpoints the simulator config's size, else
unknown). The calibration describes the camera that recorded the
source: its size C is the size of the source's frames.

* Neither ``crop`` nor ``rescale``: the checkpoint's crop applies to the frames as they are, so
  they must be T (and C, with a calibration); another size is refused, both sizes named.
  T unknown: the crop is applied unchecked (a warning); a calibration still fixes the size.
* ``crop={top, bottom, left, right}``: the crop for this camera in its raw pixels, counted from
  0 at the top-left corner (negative values are refused), for frames of any size it fits (C
  with a calibration); it must lie inside the frame and keep pixels.
* ``rescale=true``: frames are resized (``cv2.INTER_AREA``) to T, then cropped as in training;
  a calibration is resized with them (``Intrinsics.resize``; distortion coefficients hold at
  any scale). The source and the calibration need T's aspect ratio (within
  ``ASPECT_TOLERANCE``). T unknown: frames are resized to C (the crop taken to be in the
  calibration's pixels, a warning); neither known: refused.
* ``crop`` with ``rescale``: refused (the one is in the source's pixels, the other makes the
  frames the training size for the checkpoint's crop).
* A ``camera=canonical`` checkpoint has no crop: each frame is warped from the calibration
  (required; frames of its size C, any C) into the canonical camera, so ``crop`` and
  ``rescale`` are refused.

The orientation maps are computed for the crop used on the camera at the size it is applied to,
and the overlay outlines that crop. The plan's ``contract`` is a new ``FrameContract`` for this
camera (``with_crop``, ``with_raw_size``): the checkpoint's own is never edited.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.frame_contract import FrameContract, crop_bounds, size_text
from steerlab.errors import ConfigError

log = logging.getLogger("steerlab.predict")

#: Largest relative difference of width/height accepted when ``rescale`` resizes frames.
ASPECT_TOLERANCE = 0.01
CROP_HINT = "crop={top:T,bottom:B,left:L,right:R} (this camera's raw pixels)"


def _aspect_differs(a: tuple[int, int], b: tuple[int, int]) -> bool:
    return abs((a[0] / a[1]) / (b[0] / b[1]) - 1.0) > ASPECT_TOLERANCE


def _with_aspect(size: tuple[int, int]) -> str:
    return f"{size_text(size)} (aspect {size[0] / size[1]:.3f})"


@dataclass(frozen=True)
class Framing:
    """The plan for one camera: ``contract`` (its ``crop`` the crop used, its ``raw_size`` the
    size of the frames it is applied to, None: checked against each frame), ``camera`` (the
    calibration at that size, None without one), ``resize_to`` (rescale: frames resized to this
    size first)."""

    contract: FrameContract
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
        raw = self.contract.raw_size
        if raw is not None and size != raw:
            raise ConfigError(
                f"source={source} is {size_text(size)} but the checkpoint's crop "
                f"({self.contract.crop_text()}) is for {size_text(raw)} frames (its training "
                f"frames); give {CROP_HINT} or rescale=true to resize frames to {size_text(raw)} "
                "(same aspect ratio)"
            )
        if raw is None:  # the crop must fit these frames
            try:
                crop_bounds(self.contract.crop, size, from_end=not self.user_crop)
            except ConfigError as exc:
                raise ConfigError(f"{exc} (source={source})", "crop") from None
        return False

    def crop_box(self, width: int, height: int) -> tuple[int, int, int, int]:
        """(top, bottom, left, right) of the crop used in a frame of ``width`` x ``height``
        (after the resize of ``rescale``)."""
        return self.contract.bounds((width, height))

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
    contract: FrameContract,
    calibration: Intrinsics | None = None,
    crop: Crop | None = None,
    rescale: bool = False,
    calibration_name: str = "<calibration>",
) -> Framing:
    """The ``Framing`` of a checkpoint's ``contract`` for a camera: the rules of the module
    docstring. Raises ``ConfigError`` for a combination they refuse; logs a warning where a
    size check is impossible."""
    cal = None if calibration is None else (calibration.width, calibration.height)
    plan = {
        "calibration_size": cal,
        "calibration_name": calibration_name,
        "training_size": contract.raw_size,
        "user_crop": crop is not None,
    }
    if contract.canonical is not None:
        return _canonical(contract, calibration, crop, rescale, calibration_name, plan)
    if crop is not None and rescale:
        raise ConfigError(
            "crop= and rescale=true exclude each other: crop= is the crop in the source's own "
            "pixels, rescale=true resizes frames to the training frames' size for the "
            "checkpoint's crop; give one of them"
        )
    if crop is not None:
        try:
            used = contract.with_crop(crop, cal)
        except ConfigError as exc:
            raise ConfigError(
                f"{exc} (the frames of calibration={calibration_name})", "crop"
            ) from None
        return Framing(used, calibration, None, **plan)
    if rescale:
        return _rescaled(contract, calibration, calibration_name, plan)
    return _as_trained(contract, calibration, calibration_name, plan)


def _canonical(
    contract: FrameContract,
    calibration: Intrinsics | None,
    crop: Crop | None,
    rescale: bool,
    name: str,
    plan: dict,
) -> Framing:
    """A ``camera=canonical`` checkpoint: the camera's calibration decides the warp, so it is
    required, and ``crop=`` / ``rescale=`` (which would change the warp's frames) are refused."""
    if calibration is None:
        raise ConfigError(
            "calibration is required: this checkpoint is camera=canonical (each frame is "
            "warped from its camera's calibration into the canonical camera); give "
            "calibration=FILE (python -m steerlab.calibrate writes one)",
            "calibration",
        )
    if crop is not None or rescale:
        option = "crop=" if crop is not None else "rescale=true"
        raise ConfigError(
            f"{option} is not used with a camera=canonical checkpoint: the warp from "
            f"calibration={name} decides what the network sees; leave {option} out",
            "crop" if crop is not None else "rescale",
        )
    return Framing(contract.with_raw_size(plan["calibration_size"]), calibration, None, **plan)


def _rescaled(
    contract: FrameContract, calibration: Intrinsics | None, name: str, plan: dict
) -> Framing:
    """``rescale=true``: frames (and the calibration) resized to the training size."""
    trained, cal = contract.raw_size, plan["calibration_size"]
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
            contract.crop_text(),
            size_text(target),
        )
    camera = calibration
    if calibration is not None and cal != target:
        if _aspect_differs(cal, target):
            raise ConfigError(
                f"calibration={name} is for {_with_aspect(cal)} but the "
                f"checkpoint's training frames were {_with_aspect(target)}; rescale=true "
                f"needs the same aspect ratio (within {ASPECT_TOLERANCE:.0%}): give "
                f"{CROP_HINT} instead"
            )
        camera = calibration.resize(*target)
    used = _for_size(contract, target, "the checkpoint's crop does not fit the rescaled frames")
    return Framing(used, camera, target, **plan)


def _as_trained(
    contract: FrameContract, calibration: Intrinsics | None, name: str, plan: dict
) -> Framing:
    """Neither ``crop`` nor ``rescale``: the checkpoint's crop on the frames as they are."""
    trained, cal = contract.raw_size, plan["calibration_size"]
    if trained is not None and cal is not None and cal != trained:
        raise ConfigError(
            f"calibration={name} is for {size_text(cal)} frames but the "
            f"checkpoint's crop ({contract.crop_text()}) is for {size_text(trained)} frames (its "
            f"training frames); give {CROP_HINT} or rescale=true to resize frames to "
            f"{size_text(trained)} (same aspect ratio)"
        )
    if trained is None:
        log.warning(
            "predict: the checkpoint does not record the raw frame size its crop (%s) was given "
            "for (preprocess.raw_size; an older checkpoint): the crop is applied to the frames "
            "as they are, their size unchecked%s",
            contract.crop_text(),
            "" if cal is None else f" (they must have the calibration's {size_text(cal)})",
        )
    if trained is not None or cal is None:
        return Framing(contract, calibration, None, **plan)
    used = _for_size(contract, cal, f"calibration={name}: the checkpoint's crop does not fit")
    return Framing(used, calibration, None, **plan)


def _for_size(contract: FrameContract, size: tuple[int, int], what: str) -> FrameContract:
    """``contract`` for frames of ``size``, or ``ConfigError`` saying ``what``."""
    try:
        return contract.with_raw_size(size)
    except ConfigError as exc:
        raise ConfigError(f"{what} ({exc})", "crop") from None
