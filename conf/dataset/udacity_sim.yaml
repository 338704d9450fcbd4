# Udacity driving simulator recordings (driving_log.csv + IMG/): dataset=udacity_sim dataset.root=PATH
name: udacity_sim
root: ???
cameras: [center]       # any of center, left, right; each camera is its own sequence
# added to a camera's labels, degrees (0.2 normalised units = 5 degrees, towards the lane centre)
camera_offset_deg: {center: 0.0, left: 5.0, right: -5.0}
crop: {top: 60, bottom: -25, left: null, right: null}     # 320x160 images: sky and bonnet off
hfov_deg: 60.0          # no calibration ships: assumed horizontal field of view (degrees)
calibration: null       # a calibration YAML (python -m steerlab.calibrate) overrides hfov_deg
frame_rate_hz: 15.0     # frame timing when an image name carries no clock (Hz)
max_gap_s: 1.0          # a longer jump of the clock (seconds) starts a new sequence
chunk_frames: 300       # sequences are cut into chunks of at most this many frames; null = no cut
split_ratios: [0.7, 0.15, 0.15]   # chunks are assigned to splits; unless root has train/ val/ test/
split_seed: 0
on_bad_frame: error     # error: stop and list every problem | skip: drop bad frames
progress: true
