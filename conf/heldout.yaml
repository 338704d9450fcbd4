# A finished training run through a camera it never saw:
#   python -m steerlab.heldout run=DIR                  # one run folder
#   python -m steerlab.heldout "run='outputs/multiruns/2026-12-24_*/*'"   # every finished run a glob finds
# Renders the run's test split again through the held-out camera (the same roads and labels)
# and predicts it with the run's best checkpoint; drives the run's held-out roads through that
# camera; logs heldout_camera/... metrics into the run's MLflow run (python -m steerlab.report
# shows them beside the run's own: the held-out camera table) and writes
# <run folder>/heldout_camera/. Simulator runs only.
defaults:
  - paths: default
  - hydra: default
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

task_name: heldout
run: ???               # a training run folder, or a glob of run folders (quote it); relative to the cwd
heldout:               # the held-out camera (experiment=camera_shift's, outside the recipe's 50-80 degrees, 3 %)
  hfov_deg_range: [80.0, 85.0]        # degrees: horizontal field of view, drawn per sequence
  principal_shift_frac: [0.08, 0.03]  # principal point's offset from the centre (fractions of width, height)
  test: true           # test the run's test split rendered through it
  drive: true          # drive the run's held-out roads through it
  episodes: 16         # roads per world (the first of the run's own roads); null: all of them
redo: false            # evaluate again a run that already has heldout_camera/heldout.json
mlflow: true           # log the metrics into the training run's MLflow run

hydra:
  run:
    dir: ${paths.outputs_dir}/heldout/${now:%Y-%m-%d_%H-%M-%S}
