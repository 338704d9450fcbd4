# @package _global_
# variant=more_data: more training sequences (and fewer epochs over them) than the baseline.
# THE values of the more-data step (measured: docs/closed-loop.md); viewpoint.yaml and
# balanced.yaml repeat them (each variant adds one change to the one before; a test composes
# the variants and checks that they agree).
variant:
  name: more_data
dataset:
  sim:
    n_train: 400          # training sequences of 80 frames (baseline: 100)
    scenario: mixed       # of all four worlds: rural, highway, urban, obstacles (baseline: rural)
trainer:
  max_epochs: 4           # 128,000 training frames seen, as the baseline's 12 x 8,000 (x 4/3)
