# @package _global_
# The whole pipeline (simulator generation included) on tiny data, in seconds.
# The simulator's tiny size is in debug_data/smoke_sim.yaml (only applied with dataset=sim).
dataset:
  progress: false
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
closed_loop:             # used by steerlab.drive and by training with closed_loop.enabled
  scenarios: [rural, obstacles]
  episodes: 1
  distance_m: 120.0
  video_max_frames: 40
