# @package _global_
# The whole pipeline (simulator generation included) on tiny data, in seconds.
dataset:
  progress: false
  sim:
    n_train: 3
    n_val: 1
    n_test: 1
    frames_per_sequence: 40
data:
  seq_len: 8
  batch_size: 4
  num_workers: 0
trainer:
  max_epochs: 1
  log_every_n_steps: 1
  enable_model_summary: false
callbacks:
  progress_bar:
    refresh_rate: 0
