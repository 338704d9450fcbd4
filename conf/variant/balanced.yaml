# @package _global_
# variant=balanced: viewpoint + balanced clip sampling (clips drawn evenly over |steering| bins).
variant:
  name: balanced
dataset:
  sim:
    n_train: 400          # as more_data.yaml
    scenario: mixed       # as more_data.yaml
    viewpoint_copies: 1   # as viewpoint.yaml
trainer:
  max_epochs: 2           # the same 128,000 frames seen as more_data (twice the frames, half the epochs)
data:
  sampling:
    balanced: true        # + training clips weighted by their steering magnitude
