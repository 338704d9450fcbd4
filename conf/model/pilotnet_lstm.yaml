# The paper's model: PilotNet (no batch norm, FC 1024) + LSTM(256).
net:
  batch_norm: false
  activation: relu        # relu | elu
  fc_dim: 1024            # null: no FC (flattened conv5 features go to the LSTM)
  dropout: 0.0
  lstm_hidden: 256
  lstm_layers: 1
  output_scale_deg: 10.0  # head output x this = degrees
optimizer:
  lr: 1.0e-3
  weight_decay: 0.0
scheduler:                # lr x gamma every every_frames labelled frames, floor min_lr
  gamma: 0.5
  every_frames: 40000
  min_lr: 1.0e-5
