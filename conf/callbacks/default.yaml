model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "epoch{epoch:03d}-acc{val/acc@5:.4f}"
  monitor: val/acc@5
  mode: max
  save_last: true
  save_top_k: 1
  auto_insert_metric_name: false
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
