# @package _global_
# Camera shift, wide training cameras: RGB vs orientations when the held-out camera lies inside the training range.
# As camera_shift, but train and val cameras span 50-85 degrees of field of view and principal
# points up to 9 % of the size off centre, so the held-out test and driving camera (80-85
# degrees, principal point +8 % of the width, +3 % of the height) is new but not outside them.
#   python -m steerlab.train -m experiment=camera_shift_wide [budget=...]
#   python -m steerlab.report experiment=camera_shift_wide
defaults:
  - override /loss: steeringloss2
  - override /camera: native    # the paper's input: each camera's own frames
task_name: camera_shift_wide
dataset:
  sim:
    scenario: mixed
    frames_per_sequence: 120
    hfov_deg_range: [50.0, 85.0]            # degrees (train and val cameras)
    principal_offset_frac: 0.09
    test_hfov_deg_range: [80.0, 85.0]       # degrees (the held-out test and driving camera)
    test_principal_shift_frac: [0.08, 0.03]
closed_loop:
  enabled: true
hydra:
  sweeper:
    params:
      fusion: none,input,conv4
      seed: 0,1,2
