"""steerlab's Optuna sweeper where Hydra looks for sweepers: the ``hydra_plugins`` package.

Hydra instantiates a sweeper only from a class of this package (``hydra.core.plugins`` refuses
any other: "not the hydra_plugins package"), so ``conf/hydra/sweeper/steerlab_optuna.yaml``
names this subclass; the code is ``steerlab.search.sweeper.OptunaSweeper``. Hydra finds it by
scanning this package (a wheel install); an editable install cannot be scanned (setuptools'
PEP 660 import hooks), so ``steerlab.train`` registers it by name before Hydra starts.
"""

from steerlab.search import sweeper


class SteerlabOptunaSweeper(sweeper.OptunaSweeper):
    """``hydra/sweeper=steerlab_optuna``: see ``steerlab.search``."""
