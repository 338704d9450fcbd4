# @package _global_
# budget=smoke: the whole sweep in seconds per run (checks that everything runs; numbers are noise).
# With dataset=sim the data set is tiny too (budget_data/smoke_sim.yaml).
trainer:
  max_epochs: 1
  log_every_n_steps: 1
data:
  seq_len: 8
  num_workers: 0
closed_loop:          # experiments that drive (closed_loop, camera_shift): a short drive
  scenarios: [rural, obstacles]
  episodes: 1
  distance_m: 120.0
  video_max_frames: 40
