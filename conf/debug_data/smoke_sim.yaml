# @package _global_
# debug=smoke on the built-in simulator: a tiny data set (train.yaml picks this file by the
# debug and dataset choices, "<debug>_<dataset>", so other readers never see these keys).
dataset:
  sim:
    n_train: 3
    n_val: 1
    n_test: 1
    frames_per_sequence: 40
