# @package _global_
# variant=orientations: balanced + the camera's orientation maps at the network input (the paper's
# method): with RGB only, a camera whose principal point is off-centre looks like a car that is
# off-centre, and the model drives the whole road beside the lane centre (docs/closed-loop.md).
variant:
  name: orientations
dataset:
  sim:
    n_train: 400          # as more_data.yaml
    scenario: mixed       # as more_data.yaml
    viewpoint_copies: 1   # as viewpoint.yaml
trainer:
  max_epochs: 2           # as viewpoint.yaml
data:
  sampling:
    balanced: true        # as balanced.yaml
fusion:
  at: input               # + HA/VA maps concatenated to the RGB input (conf/fusion/input.yaml)
