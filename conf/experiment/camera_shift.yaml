# @package _global_
# Camera shift: RGB vs orientations, tested and driven through a camera never seen in training.
# Train and validate on cameras with a 50-70 degree field of view and a nearly centred principal
# point; test and drive through a held-out camera (80-85 degrees, principal point 8 % of the
# width right and 3 % of the height down).
#   python -m steerlab.train -m experiment=camera_shift [budget=...]
#   python -m steerlab.report experiment=camera_shift
defaults:
  - override /loss: steeringloss2
  - override /camera: native    # the paper's input: each camera's own frames
task_name: camera_shift
dataset:
  sim:
    scenario: mixed
    frames_per_sequence: 120
    hfov_deg_range: [50.0, 70.0]            # degrees (train and val cameras)
    principal_offset_frac: 0.02
    test_hfov_deg_range: [80.0, 85.0]       # degrees (the held-out test and driving camera)
    test_principal_shift_frac: [0.08, 0.03]
closed_loop:
  enabled: true
hydra:
  sweeper:
    params:
      fusion: none,input,conv4
      seed: 0,1,2
