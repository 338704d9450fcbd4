# @package _global_
dataset:
  sim:
    n_train: 40
    n_val: 10
    n_test: 20
