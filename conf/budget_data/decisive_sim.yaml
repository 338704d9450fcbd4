# @package _global_
# budget=decisive on the simulator: 100 / 10 / 200 sequences of 80 frames (a large test split
# costs only inference and takes the test set's share out of the seed spread), and the learning
# rate halved after every epoch (8,000 labelled frames) so that the last weights settle.
dataset:
  sim:
    n_train: 100
    n_val: 10
    n_test: 200
model:
  scheduler:
    every_frames: 8000
