# LiVi-Set prepared data (dbnet-2018 layout): dataset=livi dataset.root=PATH/dbnet-2018
name: livi
root: ???
images: dvr_66x200      # dvr_66x200 (already 200x66) | dvr_1920x1080 (originals; set a crop)
# raw-image rows/cols (pixels, Python slices) kept before the resize to data.height x data.width
crop: {top: null, bottom: null, left: null, right: null}
# LiVi-Set ships no calibration: the released code's assumption, a horizontal field of view in
# degrees with the principal point at the image centre. A calibration YAML overrides it.
hfov_deg: 60.0
calibration: null
frame_rate_hz: 10.0     # no timestamps ship either: frames are numbered at this rate (Hz)
on_bad_frame: error     # error: stop and list every problem | skip: drop bad frames
progress: true
