# @package _global_
dataset:
  sim:
    n_train: 3
    n_val: 1
    n_test: 1
    frames_per_sequence: 40
