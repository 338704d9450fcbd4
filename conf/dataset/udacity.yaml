# Udacity challenge 2 ROS-bag exports (interpolated.csv per recording): dataset=udacity dataset.root=PATH
name: udacity
root: ???
cameras: [center]       # any of center, left, right; each camera is its own sequence
# added to a camera's labels, degrees of steering-wheel angle (labels are converted from radians)
camera_offset_deg: {center: 0.0, left: 0.0, right: 0.0}
crop: {top: 200, bottom: null, left: null, right: null}   # 640x480 images: drop the sky
hfov_deg: 60.0          # no calibration ships: assumed horizontal field of view (degrees)
calibration: null       # a calibration YAML (python -m steerlab.calibrate) overrides hfov_deg
split_ratios: [0.7, 0.15, 0.15]   # whole recordings; unless root has train/ val/ test/
split_seed: 0
on_bad_frame: error     # error: stop and list every problem | skip: drop bad frames
progress: true
