# steerlab's Optuna sweeper (steerlab/search/): python -m steerlab.train -m hparams_search=<name>
# Each trial is one training job (one MLflow run, in the experiment task_name); the study lives in
# the database `storage` and a rerun of the same command resumes it (docs/experiments.md).
_target_: hydra_plugins.steerlab_optuna_sweeper.SteerlabOptunaSweeper
_recursive_: false          # the sweeper makes the sampler itself (a bad one: one error line)
study_name: ${task_name}    # letters, digits, _ - . ; the study is resumed by this name
storage: sqlite:///${paths.outputs_dir}/optuna.db   # beside the MLflow store; null: in memory (no resume)
direction: maximize         # maximize | minimize the value each job returns (optimized_metric)
n_trials: 20                # complete trials the study is to have (a rerun runs the missing ones)
n_jobs: 1                   # trials asked and launched together (in parallel: hydra/launcher=joblib)
sampler:                    # any class of optuna.samplers, with its arguments
  _target_: optuna.samplers.TPESampler
  seed: 0                   # + the trials the study already has: a resumed search draws new points
  n_startup_trials: 10      # random trials before TPE models the results
# the search space, in Hydra's sweep grammar: {config key: sweep}; a plain value is fixed
#   interval(a, b) | tag(log, interval(a, b)) | int(interval(a, b)) | range(a, b[, step]) | choice(x, y)
params: null
