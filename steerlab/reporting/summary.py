"""The report's MLflow summary run: a run named ``report`` in the experiment's MLflow experiment
holding the report's files and its tables as MLflow tables, one per selection (budget, data
sets): a new report of the same selection replaces the earlier one (MLflow's soft delete;
``mlflow gc`` purges it). It is opened with ``steerlab.runs.tracking.tracked_run``."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from steerlab.reporting.mlflow_runs import SUMMARY_TAG, search_runs, store_uri
from steerlab.reporting.tables import ReportTable
from steerlab.runs.tracking import tracked_run

#: tag naming the selection (budget, data sets) a summary run reports on
SELECTION_TAG = "steerlab.report.selection"
SUMMARY_RUN_NAME = "report"


def summary_runs(tracking_uri: str | None, mlflow_experiment: str, selection: str) -> list[str]:
    """The ids of the (not deleted) summary runs of ``selection`` in the experiment."""
    found = search_runs(tracking_uri, mlflow_experiment)
    columns = (f"tags.{SUMMARY_TAG}", f"tags.{SELECTION_TAG}")
    if not all(c in found for c in columns):
        return []
    mine = (found[columns[0]] == "true") & (found[columns[1]] == selection)
    return list(found.loc[mine, "run_id"])


def log_summary_run(
    tracking_uri: str | None,
    mlflow_experiment: str,
    files: Iterable[str | Path],
    table: ReportTable,
    selection: str,
    tags: dict[str, str] | None = None,
    tables: Iterable[ReportTable] = (),
) -> str:
    """Log ``files`` and ``table`` (``paper_table.json``, an MLflow table) to a new run named
    ``report`` (tags ``steerlab.report=true``, ``steerlab.report.selection=<selection>``) in the
    MLflow experiment, then delete the earlier summary runs of the same selection; each of
    ``tables`` (e.g. the closed-loop table) is logged too, as ``<name>_table.json``.
    Returns the new run's id."""
    uri = store_uri(tracking_uri)
    earlier = summary_runs(uri, mlflow_experiment, selection)
    run_tags = {SUMMARY_TAG: "true", SELECTION_TAG: selection, **(tags or {})}
    with tracked_run(uri, mlflow_experiment, SUMMARY_RUN_NAME, run_tags) as run:
        run.log_params({"experiment": table.experiment, "complete": str(table.complete).lower()})
        for path in files:
            run.log_artifact(path)
        run.client.log_table(run.run_id, data=table.frame(), artifact_file="paper_table.json")
        for extra in tables:
            run.client.log_table(
                run.run_id, data=extra.frame(), artifact_file=f"{extra.name}_table.json"
            )
    for run_id in earlier:
        run.client.delete_run(run_id)
    return run.run_id
