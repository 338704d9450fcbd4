"""Expected runs that another experiment already trained: a grid run its own MLflow experiment
lacks is filled with the FINISHED run of the same store whose results fingerprint
(``steerlab.runs.fingerprints``) equals that of the run the sweep would have trained: Table 2's RGB
row is Table 1's SteeringLoss2 row, Table 3's input row is Table 2's orientation row
(``steerlab.train`` with ``reuse=true`` skips them for that reason)."""

from __future__ import annotations

import pandas as pd
from mlflow import MlflowClient

from steerlab.reporting.grid import ExperimentConfigs, run_title
from steerlab.reporting.mlflow_runs import load_runs
from steerlab.reporting.selection import Problem, Selection
from steerlab.runs.contract import TAG_CONFIG_FINGERPRINT
from steerlab.runs.fingerprints import finished_run_with


def fill_reused(sel: Selection, tracking_uri: str, experiment: ExperimentConfigs) -> Selection:
    """``sel`` with each ``missing`` expected run that another experiment of the store has
    (same results fingerprint, FINISHED) taken from there: its status line says ``finished``
    (detail ``reused: ...``), its run joins ``sel.runs``, and a ``reused`` note replaces the
    ``missing`` problem; the fingerprints are ``experiment.row_fingerprints``'. Changes
    ``sel`` in place and returns it."""
    st = sel.status
    missing = st[st["status"] == "missing"]
    if missing.empty:
        return sel
    wanted = sorted({(r.row, r.dataset) for r in missing.itertuples(index=False)})
    fingerprints = experiment.row_fingerprints(sel.grid, wanted, sel.budget)
    client = MlflowClient(tracking_uri)
    loaded: dict[str, pd.DataFrame] = {}
    own = sel.grid.mlflow_experiment
    borrowed, done = [], set()
    for i, line in missing.iterrows():
        of_seed = fingerprints.get((line["row"], line["dataset"]))
        if of_seed is None:
            continue
        fingerprint = of_seed(int(line["seed"]))
        run = finished_run_with(client, fingerprint)
        if run is None:
            continue
        name = client.get_experiment(run.info.experiment_id).name
        if name == own:  # a run of this experiment that does not fit its grid's tags
            continue
        if name not in loaded:
            loaded[name] = load_runs(tracking_uri, name)
        found = loaded[name][loaded[name]["run_id"] == run.info.run_id]
        if found.empty:
            continue
        detail = (
            f"run {run.info.run_id} of experiment {name}, the same {TAG_CONFIG_FINGERPRINT} "
            f"{fingerprint}"
        )
        st.loc[i, ["status", "mlflow_status", "run_id", "runs", "detail"]] = [
            "finished",
            "FINISHED",
            run.info.run_id,
            1,
            f"reused: {detail}",
        ]
        title = run_title(sel.grid, line["dataset"], line["row"], int(line["seed"]))
        done.add(title)
        sel.problems.append(Problem("reused", title, detail, run.info.run_id))
        borrowed.append(found)
    if borrowed:
        sel.runs = pd.concat([sel.runs, *borrowed], ignore_index=True)
        sel.problems[:] = [p for p in sel.problems if not (p.kind == "missing" and p.what in done)]
    return sel
