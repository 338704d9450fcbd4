"""Shared test helpers (``from helpers.commands import run_main``); the fixtures built on them
are in ``tests/conftest.py``.

- ``commands``: a command in a subprocess (``run_command``) or in this process (``run_main``,
  the ``cli`` fixture), and ``one_error_line``, the check of a refusal.
- ``process_state``: Hydra's global state, logging, environment and generators put back.
- ``configs``: configs composed as the commands compose them (``compose_config``, the cached
  ``composed_config``), ``as_run``.
- ``folder_data``, ``layouts``: recordings in steerlab's folder format and in the data sets'
  own layouts; ``chessboard``: calibration photos; ``tiny_nets``: tiny checkpoints;
  ``report_store``: MLflow stores filled like a sweep's, ``grid_of``; ``loky_probe``: a
  sweep job's process pool in a loky worker.
"""
