# @package _global_
# variant=viewpoint: more_data + the simulator's viewpoint augmentation (a shifted copy of each sequence).
variant:
  name: viewpoint
dataset:
  sim:
    n_train: 400          # as more_data.yaml
    scenario: mixed       # as more_data.yaml
    viewpoint_copies: 1   # + one copy of each training sequence seen from a shifted, yawed pose
trainer:
  max_epochs: 2           # the same 128,000 frames seen as more_data (twice the frames, half the epochs)
