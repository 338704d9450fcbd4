"""The Optuna study of a hyperparameter search: opened or resumed by name, its trials asked and
told in batches (ask-and-tell), its best trial reported.

``Search.run`` asks ``n_jobs`` trials at a time, hands their overrides to ``launch`` (the
sweeper's Hydra launcher: one training job, one MLflow run, per trial) and tells the study what
each job returned: a number completes the trial; anything else (``None``: a job that failed and
was recorded, ``steerlab.runs.sweeps``; an exception: a job that crashed) fails it. A run of the
search launches the trials the study still misses, ``n_trials`` less its complete trials, and
no more: failed trials are not retried within the run; rerunning the same command runs the
ones still missing. A crash (a bug) is raised again once its batch is told.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from numbers import Real
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.storages import BaseStorage, InMemoryStorage, RDBStorage
from optuna.trial import FrozenTrial, Trial, TrialState

from steerlab.errors import ConfigError, write_error
from steerlab.search.space import SearchSpace, element_text

log = logging.getLogger("steerlab.search")

#: the MLflow tags of a trial's run: each trial's job gets ``++tags.<tag>=...``, and the
#: training config's ``tags`` are its run's tags (``conf/logger/mlflow.yaml``)
TAG_TRIAL = "optuna_trial"
TAG_STUDY = "optuna_study"
#: what a search writes into its sweep folder (as lightning-hydra-template's Optuna sweeper)
RESULTS_FILE = "optimization_results.yaml"

#: ``launch(batch, first_job)``: run a batch of jobs (each a list of overrides) numbered from
#: ``first_job``; returns each job's return value, or the exception of a job that crashed
Launch = Callable[[list[list[str]], int], Sequence[Any]]


def trial_tags(number: int, study_name: str) -> list[str]:
    """The overrides that tag trial ``number``'s MLflow run with it and its study."""
    return [f"++tags.{TAG_TRIAL}={number}", f"++tags.{TAG_STUDY}='{study_name}'"]


def open_storage(url: str | None) -> BaseStorage:
    """The study database at ``url`` (its tables made; for SQLite its folder too), or an
    in-memory storage for None."""
    if url is None:
        return InMemoryStorage()
    prefix = "sqlite:///"
    if url.startswith(prefix):
        path = Path(url[len(prefix) :].split("?", 1)[0])
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise write_error(exc, path.parent, "the study folder") from exc
    try:
        return RDBStorage(url)
    except Exception as exc:  # a malformed URL, a database that cannot be opened
        reason = " ".join(str(exc).split())
        raise ConfigError(f"storage={url!r} could not be opened: {reason}", "storage") from None


def trials_in(storage: BaseStorage, study_name: str) -> int:
    """How many trials (of any state) the study ``study_name`` has; 0 if there is none."""
    try:
        study_id = storage.get_study_id_from_name(study_name)
    except KeyError:
        return 0
    return len(storage.get_all_trials(study_id, deepcopy=False))


def open_study(storage: BaseStorage, study_name: str, direction: str, sampler: Any) -> optuna.Study:
    """The study ``study_name``: made, or loaded as it is; a loaded study must have
    ``direction``."""
    study = optuna.create_study(
        storage=storage,
        sampler=sampler,
        study_name=study_name,
        direction=direction,
        load_if_exists=True,
    )
    found = study.direction.name.lower()
    if found != direction:
        raise ConfigError(
            f"direction={direction!r}: the study {study_name!r} in this storage was made with "
            f"direction={found!r}: give another study_name for a new study",
            ("direction", "study_name"),
        )
    return study


@dataclass
class Search:
    """The trials of ``study`` over ``space``: ``n_trials`` complete ones wanted, ``n_jobs``
    launched together. ``metric``: what the value is (the messages)."""

    study: optuna.Study
    space: SearchSpace
    n_trials: int
    n_jobs: int = 1
    metric: str = "value"
    launched: int = field(default=0, init=False)

    def complete(self) -> list[FrozenTrial]:
        return self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))

    def missing(self) -> int:
        """The complete trials the study still lacks."""
        return max(0, self.n_trials - len(self.complete()))

    def trial_overrides(self, trial: Trial | FrozenTrial) -> list[str]:
        """A trial's job: the space's overrides at its values and its tags."""
        return [
            *self.space.overrides(trial.params),
            *trial_tags(trial.number, self.study.study_name),
        ]

    def run(self, launch: Launch) -> None:
        """Launch the missing trials, ``n_jobs`` at a time (see the module docstring)."""
        to_run = self.missing()
        while to_run > 0:
            trials = [
                self.study.ask(self.space.distributions) for _ in range(min(self.n_jobs, to_run))
            ]
            try:
                returns = list(launch([self.trial_overrides(t) for t in trials], self.launched))
            except BaseException:  # the launcher itself stopped (a kill, an interrupt)
                for trial in trials:
                    self.study.tell(trial, state=TrialState.FAIL)
                raise
            crash = next((r for r in returns if isinstance(r, BaseException)), None)
            for trial, value in zip(trials, returns, strict=True):
                self._tell(trial, value)
            self.launched += len(trials)
            to_run -= len(trials)
            if crash is not None:
                raise crash

    def _tell(self, trial: Trial, value: Any) -> None:
        number = _finite(value)
        shown = " ".join(p.override(trial.params[p.name]) for p in self.space.params)
        if number is None:
            self.study.tell(trial, state=TrialState.FAIL)
            why = "crashed" if isinstance(value, BaseException) else f"returned {value!r}"
            if value is None:
                why = f"failed, or logged no {self.metric}"
            log.warning("trial %d failed (its job %s): %s", trial.number, why, shown)
            return
        self.study.tell(trial, number)
        log.info("trial %d: %s = %s: %s", trial.number, self.metric, number, shown)

    def results(self) -> Results:
        trials = self.study.get_trials(deepcopy=False)
        complete = [t for t in trials if t.state == TrialState.COMPLETE]
        best = self.study.best_trial if complete else None
        return Results(
            study_name=self.study.study_name,
            direction=self.study.direction.name.lower(),
            metric=self.metric,
            n_trials=self.n_trials,
            complete=len(complete),
            failed=sum(t.state == TrialState.FAIL for t in trials),
            best_trial=None if best is None else best.number,
            best_value=None if best is None else best.value,
            best_params={} if best is None else dict(best.params),
            best_overrides=[] if best is None else self._overrides_of(best),
        )

    def _overrides_of(self, trial: FrozenTrial) -> list[str]:
        params = {p.name: p for p in self.space.params}
        return [
            params[k].override(v) if k in params else f"{k}={element_text(v)}"
            for k, v in trial.params.items()
        ]


@dataclass(frozen=True)
class Results:
    """What a search found: its study, how many trials are complete, the best trial."""

    study_name: str
    direction: str
    metric: str
    n_trials: int
    complete: int
    failed: int
    best_trial: int | None
    best_value: float | None
    best_params: dict[str, Any]
    best_overrides: list[str]

    def as_dict(self, storage: str | None) -> dict[str, Any]:
        """The contents of ``optimization_results.yaml``."""
        return {
            "name": "steerlab_optuna",
            "study_name": self.study_name,
            "storage": storage,
            "direction": self.direction,
            "metric": self.metric,
            "n_trials": self.n_trials,
            "complete_trials": self.complete,
            "failed_trials": self.failed,
            "best_trial": self.best_trial,
            "best_value": self.best_value,
            "best_params": self.best_params,
            "best_overrides": self.best_overrides,
        }

    def lines(self, storage: str | None) -> list[str]:
        """What the search prints at its end."""
        where = storage or "memory"
        head = f"hparams_search: study {self.study_name} ({where}): {self.complete} of "
        head += f"{self.n_trials} trials complete, {self.failed} failed"
        lines = [head]
        missing = self.n_trials - self.complete
        if missing > 0:
            lines.append(f"  {missing} missing: run the same command again to run them")
        if self.best_trial is None:
            return [*lines, "  no complete trial: no best parameters yet"]
        return [
            *lines,
            f"  best trial: {self.best_trial} (MLflow tag {TAG_TRIAL}={self.best_trial})",
            f"  best value: {self.metric} = {self.best_value}",
            f"  best params: {' '.join(self.best_overrides)}",
        ]


def write_results(path: Path, content: dict[str, Any]) -> Path:
    """``content`` as YAML at ``path``, written under a temporary name and renamed."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(yaml.safe_dump(content, sort_keys=False))
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise write_error(exc, path) from exc
    return path


def _finite(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, Real):
        return None
    number = float(value)
    return number if math.isfinite(number) else None
