"""Experiment reports: the paper's tables from the training runs recorded in MLflow (the command
is ``python -m steerlab.report``, ``steerlab/report.py``).

Library (plain Python, e.g. in a notebook; the package holds the public names of its modules)::

    from steerlab.cli.experiment_grid import ComposedExperiment
    from steerlab.reporting import load_runs, paper_table, to_markdown
    grid = ComposedExperiment("table1").grid()
    runs = load_runs("sqlite:///outputs/mlflow.db", "table1", budget="standard")
    print(to_markdown(paper_table(grid, runs)))

Modules: ``grid`` (the expected runs of an experiment: an ``ExpectedGrid``), ``runs`` (reading
MLflow), ``selection`` (runs matched to the grid, what is missing), ``cells``, ``tables`` and
``closed_loop_table`` (the tables), ``paper`` (the published values), ``formats`` (Markdown,
LaTeX, CSV), ``figures``, ``html`` (the offline page), ``summary`` (the MLflow summary run),
``make`` (a whole report: ``make_report``, ``summary_text``).

What is expected comes from the experiment's config, ``conf/experiment/<name>.yaml``, composed
with the training config by Hydra: the sweep grid ``hydra.sweeper.params`` (e.g.
``loss: mae,mse,steeringloss,steeringloss2`` and ``seed: 0,1,2``) and the groups it fixes
(``override /fusion: none``), as the command line's
``steerlab.cli.experiment_grid.ComposedExperiment`` composes it; the library takes the grid it
made (an ``ExpectedGrid``) and, for ``make_report``, the experiment itself
(``grid.ExperimentConfigs``). A grid sweeps ``loss`` or ``fusion``
(table1..3, camera_shift) or both (closed_loop: one row per combination, the first key written
the outer loop, labelled e.g. "RGB · SteeringLoss2"), or ``variant`` (drive_ablation: the
variants, then the DAgger rows "+ DAgger, k iterations", matched to the training runs of
``python -m steerlab.dagger`` iterations by their tag ``dagger_iteration``). The runs are those
of the MLflow experiment named by its ``task_name`` whose tags (``dataset``, ``loss``,
``fusion``, ``seed``, ``variant``, ``budget``, ``experiment``, ``dagger_iteration``) place them
in that grid; run names are not used to place a run (every variant's runs share one).

Rules (they never average silently over what happened to finish):

* A table cell is ``mean ± std (n=k)`` over the seeds: accuracy in % of test frames, SD (of the
  predictions), MAE and RMSE in degrees; ``std`` is the sample standard deviation over seeds
  (``ddof=1``), left out when ``n=1``. ``n`` counts the values averaged (a run whose |label|
  bucket was empty has no value for that bucket's accuracy).
* Each expected (data set, row, seed) is matched to one run: the latest FINISHED one; without
  one, the latest run of any status. A cell whose seeds did not all finish says ``k/n seeds``
  (or ``missing`` when no run exists at all) and every missing, FAILED or unfinished
  (RUNNING, SCHEDULED, KILLED) run is listed. ``partial=True`` shows the mean over the finished
  seeds instead, marked ``[k/n seeds]``. An incomplete report still exits 0, saying so.
* Columns: the data sets present in the runs (or those asked for with ``dataset=``), the paper's
  data sets first; beside each paper-table cell the paper's published value (``-`` for a data
  set the paper does not have, e.g. ``sim``). The all-zeros baseline row averages
  ``baseline_zero/test/*`` over all the finished runs of each data set; the expert ceiling row
  below it, ``baseline_ceiling/test/*`` (the expert's noise-free command against the label:
  simulator data only), exists only when some of those runs logged it.
* ``budget=None`` accepts the runs of a single budget; when the experiment holds runs of several
  budgets (tags ``smoke``, ``standard``, ``paper``, ``-``) it stops and asks for one: averaging
  over budgets would mix models trained for different lengths.
* Runs of the MLflow experiment that do not fit the grid (another experiment tag, fusion, loss or
  seed) are listed as notes and left out; so are earlier duplicates of a run.
* The summary run: each report logs its files to a run named ``report`` (tags
  ``steerlab.report=true``, ``steerlab.report.selection=budget=...;datasets=...``) in the same
  MLflow experiment, with the paper table as an MLflow table (``paper_table.json``). The earlier
  summary run of the same selection is then deleted (MLflow's soft delete; ``mlflow gc`` purges
  it), so there is one summary run per selection. ``load_runs`` ignores these runs.
* The closed-loop table (``closed_loop_table``) exists when the selected runs drove (metric
  ``drive/overall/autonomy``, logged by ``steerlab.train`` with ``closed_loop.enabled=true``):
  per grid row the open-loop val/test acc@5 (%) and test MAE (deg) beside the closed-loop
  autonomy (%), interventions/km, mean and max |lateral| (m), collisions, whiteness (deg/s),
  the autonomy of each driven scenario and the wall time (minutes, ``runs.WALL_TIME``: from
  MLflow's run times; a DAgger row's from the start of its DAgger run), with the same cell
  rules; reference rows: the expert driver, zero steering (``drive/expert/...``,
  ``drive/zero/...``), the all-zeros baseline and, where logged, the expert ceiling; where the
  runs logged it, a column of the share of the zero-to-ceiling gap closed on test acc@5
  (``gap_closed/test/acc@5``).

Files written to ``out``: ``paper_table.{md,tex,csv}``, ``extended_table.{md,tex,csv}``,
``closed_loop_table.{md,tex,csv}`` (only when there is one; CSV in long form: one line per cell
with mean, std, n, expected, status and paper value), ``runs.csv``
(every expected run and its status), ``trace_<dataset>.png``, ``steering_distribution.png`` and
``report.html`` (self-contained: figures as ``data:`` URIs, inline CSS, no scripts, opens
offline). ``html.html_dom_ids`` lists the element ids a browser test can look for.
"""

from steerlab.reporting.cells import Cell
from steerlab.reporting.closed_loop_table import closed_loop_table, has_drive_metrics
from steerlab.reporting.figures import distribution_figure, trace_figure
from steerlab.reporting.formats import to_csv, to_latex, to_markdown
from steerlab.reporting.grid import ExpectedGrid, ExperimentConfigs, list_experiments
from steerlab.reporting.html import external_references, html_dom_ids, html_report
from steerlab.reporting.make import Report, make_report, summary_text
from steerlab.reporting.mlflow_runs import load_runs, read_predictions
from steerlab.reporting.selection import Problem, Selection, run_status, select
from steerlab.reporting.summary import log_summary_run
from steerlab.reporting.tables import ReportTable, extended_table, paper_table

__all__ = [
    "Cell",
    "ExpectedGrid",
    "ExperimentConfigs",
    "Problem",
    "Report",
    "ReportTable",
    "Selection",
    "closed_loop_table",
    "distribution_figure",
    "extended_table",
    "external_references",
    "has_drive_metrics",
    "html_dom_ids",
    "html_report",
    "list_experiments",
    "load_runs",
    "log_summary_run",
    "make_report",
    "paper_table",
    "read_predictions",
    "run_status",
    "select",
    "summary_text",
    "to_csv",
    "to_latex",
    "to_markdown",
    "trace_figure",
]
