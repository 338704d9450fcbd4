# @package _global_
# budget=paper: the released code's schedule: 300 epochs of batch 16, Adam, learning rate x0.7
# every 200k samples with a floor of 1e-5; the best checkpoint by validation accuracy at 5 deg.
# (The learning rate itself stays the model's: 3e-4 for the paper model, 1e-3 with model=released.)
trainer:
  max_epochs: 300
data:
  batch_size: 16
model:
  scheduler:
    gamma: 0.7
    every_frames: 200000
    min_lr: 1.0e-5
