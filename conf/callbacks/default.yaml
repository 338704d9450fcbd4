# A run's two checkpoint files (steerlab/training/callbacks.py):
model_checkpoint:         # checkpoints/best.ckpt: the best epoch by val/acc@5, replaced at each improvement; validate/test/drive after training use it
  _target_: steerlab.training.callbacks.BestCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  monitor: val/acc@5
  mode: max
last_checkpoint:          # checkpoints/last.ckpt: the last finished epoch, rewritten every epoch; resume=true continues from it
  _target_: steerlab.training.callbacks.LastCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
weight_averaging:         # an exponential moving average of the weights, validated, checkpointed and tested in place
  _target_: steerlab.training.averaging.weight_averaging   # of the raw weights (steerlab/training/averaging.py)
  decay: null             # per optimiser step, e.g. 0.999 (about the last 1,000 steps); null = off
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
epoch_summary:
  _target_: steerlab.training.callbacks.EpochSummary
rng_state:                # random generators in every checkpoint: a resumed run draws what an uninterrupted one would
  _target_: steerlab.runs.resume.RNGState
