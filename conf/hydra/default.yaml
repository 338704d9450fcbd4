# Run folders: outputs/runs/<date_time>/ (single runs), outputs/multiruns/<date_time>/<job>/ (sweeps).
run:
  dir: ${paths.outputs_dir}/runs/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.outputs_dir}/multiruns/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
# Multiruns: the MLflow store (schema, experiment) is prepared once before parallel jobs start;
# jobs in joblib workers get the standard multiprocessing start method (steerlab/cli/hydra_callbacks.py).
callbacks:
  check_sweep:            # a multirun that cannot run (a job that does not compose, a search space the schema refuses): one message, exit 2, before anything is made (steerlab/cli/sweep_check.py)
    _target_: steerlab.cli.sweep_check.CheckSweep
  check_run_folder:       # a run folder that cannot be written: one message, exit 2 (steerlab/cli/hydra_callbacks.py)
    _target_: steerlab.cli.hydra_callbacks.CheckRunFolder
  prepare_mlflow_store:
    _target_: steerlab.cli.hydra_callbacks.PrepareMLflowStore
  standard_start_method:
    _target_: steerlab.cli.hydra_callbacks.StandardStartMethod
  sweep_summary:          # after a multirun: which jobs failed and why, exit code 2 (steerlab/cli/hydra_callbacks.py)
    _target_: steerlab.cli.hydra_callbacks.SweepSummary
