"""Packaging beyond ``pyproject.toml``: the top-level ``fmu_src/`` ships inside the package.

``fmu_src/`` (the FMU slaves and their runtime) stays at the top of the source tree, and is
installed as the subpackage ``hpdob_fmu.fmu_src``, so that an installed wheel carries what
``hpdob-fmu build`` needs and the runtime modules import in-tree (``hpdob_fmu.fmu_src.timing``).
Every file below ``fmu_src/``, in any subfolder, goes in (package data ``**/*``); compiled Python
caches stay out.
"""

from setuptools import find_packages, setup

FMU_SRC_PACKAGE = "hpdob_fmu.fmu_src"

setup(
    packages=find_packages(include=["hpdob_fmu", "hpdob_fmu.*"]) + [FMU_SRC_PACKAGE],
    package_dir={FMU_SRC_PACKAGE: "fmu_src"},
    package_data={FMU_SRC_PACKAGE: ["**/*"], "hpdob_fmu.cosim": ["c_loop.c"]},  # the master's C loop
    exclude_package_data={FMU_SRC_PACKAGE: ["**/__pycache__/*", "**/*.pyc"]},
)
