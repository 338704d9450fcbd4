# Run folders: outputs/runs/<date_time>/ (single runs), outputs/multiruns/<date_time>/<job>/ (sweeps).
run:
  dir: ${paths.outputs_dir}/runs/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.outputs_dir}/multiruns/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
