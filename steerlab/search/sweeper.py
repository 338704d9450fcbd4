"""``OptunaSweeper``: the Hydra sweeper of ``python -m steerlab.train -m hparams_search=<name>``
(``steerlab.search``).

Hydra makes it from ``hydra.sweeper`` (``conf/hydra/sweeper/steerlab_optuna.yaml``) as
``hydra_plugins.steerlab_optuna_sweeper.SteerlabOptunaSweeper``: Hydra instantiates sweepers
only from classes of the ``hydra_plugins`` package (``hydra.core.plugins``), and that subclass
is this class under such a name. Like Hydra's basic sweeper it makes the launcher of
``hydra.launcher`` and hands it batches of jobs, so ``hydra/launcher=joblib`` runs a batch of
``n_jobs`` trials in parallel.

Everything the user typed is checked before the first trial: the options when Hydra sets the
sweeper up, the search space and the config of a trial (composed at one point of the space)
when the sweep starts. A refusal is one ``steerlab: error:`` line, exit code 2, and no run is
opened. (A command's multirun checks all of it earlier, against its schema, before the MLflow
store is prepared: the callback ``steerlab.cli.sweep_check.CheckSweep``; these checks are for a
config without it.)
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from hydra.core.plugins import Plugins
from hydra.core.utils import JobReturn
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf

from steerlab.errors import ConfigError, check_keys, config_scope, exit_on_user_error
from steerlab.search.options import OPTIONS, SearchOptions, make_sampler, plain

log = logging.getLogger("steerlab.search")


class OptunaSweeper(Sweeper):
    """The options are ``SearchOptions``' and ``params`` (the search space,
    ``steerlab.search.space``); they are checked in ``setup``, where a refusal is the user's."""

    def __init__(
        self,
        study_name: Any = None,
        storage: Any = None,
        direction: Any = "maximize",
        n_trials: Any = 20,
        n_jobs: Any = 1,
        sampler: Any = None,
        params: Any = None,
        **unknown: Any,
    ) -> None:
        super().__init__()
        self.given = {
            "study_name": study_name,
            "storage": storage,
            "direction": direction,
            "n_trials": n_trials,
            "n_jobs": n_jobs,
            "sampler": sampler,
        }
        self.params = params
        self.unknown = sorted(unknown)
        self.options: SearchOptions | None = None
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None
        self.launcher = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.hydra_context, self.config = hydra_context, config
        with exit_on_user_error():
            check_keys("hydra.sweeper", [*self.given, "params", *self.unknown], OPTIONS)
            with config_scope("hydra.sweeper"):
                self.options = SearchOptions(**{k: plain(v) for k, v in self.given.items()})
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )

    def sweep(self, arguments: list[str]) -> Any:
        # the study's modules import optuna: only when a search runs (Hydra's plugin scan
        # imports this module whenever a command starts)
        from steerlab.search import study as studies
        from steerlab.search.space import parse_space

        assert self.config is not None and self.options is not None
        opts = self.options
        with exit_on_user_error():
            with config_scope("hydra.sweeper"):
                loader = self.hydra_context.config_loader if self.hydra_context else None
                space = parse_space(plain(self.params), arguments, loader)
            point = space.overrides(space.first_point())
            self._check_composes([*point, *studies.trial_tags(0, opts.study_name)])
            with config_scope("hydra.sweeper"):
                make_sampler(opts.sampler)  # a sampler that cannot be made: before the database
                storage = studies.open_storage(opts.storage)
                sampler = make_sampler(opts.sampler, studies.trials_in(storage, opts.study_name))
                study = studies.open_study(storage, opts.study_name, opts.direction, sampler)
        metric = str(self.config.get("optimized_metric") or "value")
        search = studies.Search(study, space, opts.n_trials, opts.n_jobs, metric)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        log.info(
            "study %s (%s): %d of %d trials complete; launching %d, %d at a time",
            opts.study_name,
            opts.storage or "in memory",
            opts.n_trials - search.missing(),
            opts.n_trials,
            search.missing(),
            opts.n_jobs,
        )
        search.run(self._launch)
        results = search.results()
        with exit_on_user_error():
            path = studies.write_results(
                sweep_dir / studies.RESULTS_FILE, results.as_dict(opts.storage)
            )
        print("\n".join([*results.lines(opts.storage), f"  results: {path}"]), flush=True)
        return results

    def _check_composes(self, overrides: list[str]) -> None:
        """Compose one trial's config as the launcher will (a key the config does not have, a
        group option that does not exist), before any trial is asked."""
        try:
            self.validate_batch_is_legal([overrides])
        except Exception as exc:  # Hydra's composition error, about the user's keys
            reason = " ".join(str(exc).split())
            raise ConfigError(
                f"hydra.sweeper.params: a trial's config cannot be composed: {reason}"
            ) from None

    def _launch(self, batch: list[list[str]], first_job: int) -> list[Any]:
        self.validate_batch_is_legal(batch)
        assert self.launcher is not None
        return [_returned(r) for r in self.launcher.launch(batch, initial_job_idx=first_job)]


def _returned(job: JobReturn) -> Any:
    """A job's return value, or the exception of a job that crashed."""
    try:
        return job.return_value
    except Exception as exc:  # Hydra raises a crashed job's exception here
        return exc
