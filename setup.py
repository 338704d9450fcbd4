"""Ships the top-level ``conf/`` inside the package as ``steerlab/conf`` (the Hydra configs every
command composes), so a wheel install finds them; everything else is in pyproject.toml."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["steerlab", "steerlab.*"]), "steerlab.conf"],
    package_dir={"steerlab.conf": "conf"},
    package_data={"steerlab.conf": ["*.yaml", "**/*.yaml"]},
)
