"""Hyperparameter search: ``python -m steerlab.train -m hparams_search=<name>``.

An Optuna study, kept in a database beside the MLflow store, proposes each trial's values;
Hydra's launcher runs the trials as training jobs (one MLflow run each); the study is resumed
by name. The parts:

- ``space``: the search space, written in Hydra's sweep grammar (``hydra.sweeper.params``,
  ``interval(...)``, ``tag(log, ...)``, ``choice(...)``, ``range(...)``), parsed by Hydra's own
  override parser into Optuna distributions; what every trial's overrides are.
- ``options``: the sweeper's options (study name, storage, direction, trials, batch size,
  sampler), checked before anything runs.
- ``study``: opening (or resuming) the study, the ask-and-tell loop over batches of trials,
  the best trial and ``optimization_results.yaml``.
- ``sweeper``: ``OptunaSweeper``, the Hydra sweeper that wires them to Hydra's launcher; Hydra
  instantiates it as ``hydra_plugins.steerlab_optuna_sweeper.SteerlabOptunaSweeper``
  (``conf/hydra/sweeper/steerlab_optuna.yaml``): Hydra accepts sweepers only from the
  ``hydra_plugins`` package.
"""

#: the sweeper class as Hydra names it (``_target_``: conf/hydra/sweeper/steerlab_optuna.yaml)
SWEEPER_PLUGIN = "hydra_plugins.steerlab_optuna_sweeper.SteerlabOptunaSweeper"
