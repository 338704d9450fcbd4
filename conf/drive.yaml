# Closed-loop driving: python -m steerlab.drive ckpt=PATH [closed_loop.<key>=...] [output=json]
# Loads a steerlab checkpoint and lets it steer the simulator on held-out roads of each scenario;
# reports interventions, autonomy, lateral error and smoothness next to the expert and a
# zero-steering baseline; writes an MP4, a trajectory plot and report.json; logs an MLflow run.
defaults:
  - closed_loop: default
  - paths: default
  - hydra: default
  - optional debug: null      # debug=smoke: a short distance per scenario (about a minute)
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

task_name: drive
ckpt: ???              # a training checkpoint (.ckpt), e.g. outputs/runs/<date>/checkpoints/best.ckpt
output: text           # text | json (exactly one JSON object on stdout; the rest goes to stderr)
mlflow: true           # log the drive as an MLflow run (experiment ${task_name}) in paths.mlflow_uri
tags: {}

hydra:
  run:
    dir: ${paths.outputs_dir}/drive/${now:%Y-%m-%d_%H-%M-%S}
