"""What a sweep job in a joblib (loky) worker does with a process pool, as a function the worker
imports by name: a module of its own keeps the worker's imports to what the job needs."""

from __future__ import annotations

import multiprocessing

from steerlab.cli.hydra_callbacks import StandardStartMethod


def forkserver_pool_in_loky_worker() -> tuple[str | None, list[int]]:
    """The start method the worker had, and a forkserver pool's results after
    ``StandardStartMethod`` (what ``steerlab.sim.generate`` does with ``dataset.sim.workers >
    1``; without the reset the pool's children die on the start method "loky" and are
    restarted forever)."""
    before = multiprocessing.get_start_method(allow_none=True)
    StandardStartMethod().on_job_start(None, task_function=None)
    with multiprocessing.get_context("forkserver").Pool(1) as pool:
        return before, pool.map_async(abs, [-1, -2]).get(timeout=120)
