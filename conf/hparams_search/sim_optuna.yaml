# @package _global_
# Hyperparameter search: the learning rate, the batch size and SteeringLoss2's alpha, gamma and
# beta, maximising val/acc@5 of the best checkpoint (docs/experiments.md#hyperparameter-search).
#   python -m steerlab.train -m hparams_search=sim_optuna [budget=standard] [hydra.sweeper.n_trials=N]
# The study: outputs/optuna.db (study hparams_search_sim_optuna); the trials: MLflow experiment
# hparams_search_sim_optuna, tags optuna_trial and optuna_study. Rerunning the command resumes it.
defaults:
  - override /hydra/sweeper: steerlab_optuna
  - override /loss: steeringloss2

task_name: hparams_search_sim_optuna   # the MLflow experiment, and the study's name
optimized_metric: val/acc@5            # what each trial returns (steerlab/train.py)

hydra:
  sweeper:
    direction: maximize
    n_trials: 30
    n_jobs: 1
    params:
      seed: 0   # one seed for every trial (a budget's or an experiment's seed list is not searched)
      # 3e-4 trains this un-normalised network stably; 1e-3 collapsed it (conf/model/pilotnet_lstm.yaml)
      model.optimizer.lr: tag(log, interval(5e-5, 1e-3))
      data.batch_size: choice(2, 4, 8, 16)
      # SteeringLoss2 in rad (loss.unit): weight 1 + alpha |y|^gamma, smooth L1 zone |x| <= beta
      loss.alpha: tag(log, interval(0.1, 10.0))
      loss.gamma: interval(0.5, 2.0)
      loss.beta: tag(log, interval(0.01, 1.0))
