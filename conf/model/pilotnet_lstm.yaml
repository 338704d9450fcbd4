# The paper's model: PilotNet (no batch norm, FC 1024) + LSTM(256).
net:
  batch_norm: false
  activation: relu        # relu | elu
  fc_dim: 1024            # null: no FC (flattened conv5 features go to the LSTM)
  dropout: 0.0
  init: kaiming           # kaiming (He, fan-in) | torch (PyTorch's default layer init)
  lstm_hidden: 256
  lstm_layers: 1
  output_scale_deg: 10.0  # head output x this = degrees
  feature_norm: none      # none | layer (LayerNorm on the per-frame features before the LSTM)
  speed_input: false      # the car's speed (m/s, each frame's speed_mps) joins the features before the LSTM
optimizer:
  # The released code's 1e-3 (with batch norm, model=released) collapsed this un-normalised
  # network to a constant prediction mid-training on the simulator; 3e-4 trained stably.
  lr: 3.0e-4
  weight_decay: 0.0
scheduler:                # linear warm-up, then lr x gamma every every_frames labelled frames
  warmup_steps: 300       # optimiser steps; keeps Adam's first steps from collapsing the net
  gamma: 0.5
  every_frames: 40000
  min_lr: 1.0e-5
