# @package _global_
# variant=baseline: today's default (100 train sequences of 80 frames, 12 epochs); changes nothing.
# The variants are the steps of the drive ablation (conf/experiment/drive_ablation.yaml), each
# one adding a change to the one before: baseline, more_data, viewpoint, balanced.
variant:
  name: baseline
