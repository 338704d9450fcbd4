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
ckpt: ???            # a training checkpoint (.ckpt), e.g. outputs/runs/<date>/checkpoints/best.ckpt
source: ???          # a video file (.mp4, ...) or a folder of images
calibration: null    # the calibration YAML (fx, fy, cx, cy, width, height[, distortion]) of the
                     # camera that recorded the source, e.g. from python -m steerlab.calibrate.
                     # Required for a checkpoint fed orientation maps (fusion other than none);
                     # distortion -> undistorted rays. The source's frames must have its size.
# Sizes: the checkpoint's crop is in raw pixels of its training frames (preprocess.raw_size, e.g.
# 320x160 for the simulator). A source (or calibration) of another size is refused, both sizes
# named, unless crop or rescale says how to meet it. An older checkpoint without raw_size (not
# trained on the simulator) is cropped unchecked, with a warning.
crop: null           # the crop for THIS camera in its raw pixels, as dataset.crop:
                     # crop={top:252,bottom:576,left:0,right:1280} (null: the checkpoint's crop).
                     # The orientation maps follow it; the overlay outlines it
rescale: false       # true: resize frames (and the calibration) to the training frames' size
                     # (cv2.INTER_AREA) before the checkpoint's crop; the aspect ratio must match
                     # within 1%. An older checkpoint without raw_size: to the calibration's size.
                     # Excludes crop
fps: 10              # frames per second of an image folder (timestamps = index / fps), and of a
                     # video that declares no frame rate
max_frames: null     # stop after this many frames (null: all)
speed_mps: null      # the car's speed (m/s) over the whole recording, for a checkpoint that reads it
                     # (trained with model.net.speed_input=true; a recording carries no speed)
overlay: true        # write overlay.mp4: each frame with a steering wheel, a gauge and the degrees
device: cpu          # cpu | cuda (cuda:N)
threads: 1           # torch CPU threads for the batch-1 step (null: torch's default, one per
                     # core). One is as fast on an idle 2-core machine (model 550-670 frames/s
                     # either way) and stays fast when other processes share the cores (two
                     # threads then fell to 13-40 frames/s)

hydra:
  run:
    dir: ${paths.outputs_dir}/predict/${now:%Y-%m-%d_%H-%M-%S}
