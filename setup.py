"""Ships the top-level ``conf/`` inside the package as ``steerlab/conf`` (the Hydra configs every
command composes), so a wheel install finds them, and the Hydra plugin package
``hydra_plugins/steerlab_optuna_sweeper`` (Hydra takes sweepers only from ``hydra_plugins``);
everything else is in pyproject.toml."""

from setuptools import find_packages, setup

setup(
    packages=[
        *find_packages(include=["steerlab", "steerlab.*"]),
        "steerlab.conf",
        "hydra_plugins.steerlab_optuna_sweeper",
    ],
    package_dir={"steerlab.conf": "conf"},
    package_data={"steerlab.conf": ["*.yaml", "**/*.yaml"]},
)
