# The authors' released TensorFlow variant: batch norm + ReLU after each conv, no FC 1024,
# lr x0.7 every 200k samples (floor 1e-5).
defaults:
  - pilotnet_lstm
  - _self_
net:
  batch_norm: true
  activation: relu
  fc_dim: null
optimizer:
  lr: 1.0e-3
scheduler:
  warmup_steps: 0
  gamma: 0.7
  every_frames: 200000
  min_lr: 1.0e-5
