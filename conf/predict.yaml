# Steering over a recording: python -m steerlab.predict ckpt=PATH source=VIDEO_OR_FOLDER calibration=FILE
# Runs the streaming model (LSTM state carried) over every frame of a video (anything OpenCV
# reads) or of a folder of .jpg/.jpeg/.png images (numeric-aware name order), each frame cropped
# and resized as the checkpoint's training frames were, with the camera's orientation maps.
# Writes predictions.csv (frame,timestamp,steering_deg), overlay.mp4 and steering.png into the
# run folder (never beside the source) and prints the throughput.
defaults:
  - paths: default
  - hydra: default
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

task_name: predict
ckpt: ???            # a training checkpoint (.ckpt), e.g. outputs/runs/<date>/checkpoints/last.ckpt
source: ???          # a video file (.mp4, ...) or a folder of images
calibration: null    # the camera's calibration YAML (fx, fy, cx, cy, width, height[, distortion]),
                     # e.g. from python -m steerlab.calibrate. Required for a checkpoint fed
                     # orientation maps (fusion other than none); distortion -> undistorted rays.
                     # Frames must have its width x height. Without one (fusion=none only) frames
                     # are cropped as the checkpoint says at their own size, unchecked.
rescale: false       # true: resize frames of another size to the calibration's (cv2.INTER_AREA)
                     # before the crop; the aspect ratio must match within 1%
fps: 10              # frames per second of an image folder (timestamps = index / fps), and of a
                     # video that declares no frame rate
max_frames: null     # stop after this many frames (null: all)
overlay: true        # write overlay.mp4: each frame with a steering wheel, a gauge and the degrees
device: cpu          # cpu | cuda (cuda:N)
threads: 1           # torch CPU threads for the batch-1 step (null: torch's default, one per
                     # core). One is as fast on an idle 2-core machine (model 550-670 frames/s
                     # either way) and stays fast when other processes share the cores (two
                     # threads then fell to 13-40 frames/s)

hydra:
  run:
    dir: ${paths.outputs_dir}/predict/${now:%Y-%m-%d_%H-%M-%S}
