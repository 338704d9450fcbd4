# Camera calibration from chessboard photos:
#   python -m steerlab.calibrate images=DIR pattern=[9,6] out=FILE [output=json]
# Writes the calibration.yaml of steerlab's folder format (fx, fy, cx, cy, width, height,
# distortion [k1, k2, p1, p2, k3]) plus rms_px, boards_used and pattern.
defaults:
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

images: ???          # folder of chessboard photos (jpg, jpeg, png, bmp); relative to the cwd
pattern: [9, 6]      # INNER corners per row, per column (a board of 10x7 squares is [9, 6])
square_size: 1.0     # side of a square, any unit (scales the board poses, not the intrinsics)
out: ???             # calibration file to write, e.g. calibration.yaml; relative to the cwd
output: text         # text | json (one JSON object on stdout)

hydra:
  run:
    dir: ${steerlab_root:}/outputs/calibrate/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
