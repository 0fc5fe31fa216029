"""hpdob-fmu: the disturbance observers of Sariyildiz's "A High Performance Disturbance Observer".

The conventional DOb and the high-performance DOb (HPDOb) of first and second order, as a pure
core (:mod:`hpdob_fmu.core`), vectorised offline estimators (:mod:`hpdob_fmu.estimation.offline`), analysis
(:mod:`hpdob_fmu.analysis`), a monolithic reference simulator (:mod:`hpdob_fmu.loop.monolithic`), FMI 2.0
Co-Simulation FMUs built with PythonFMU, and a co-simulation master on FMPy.
"""

__version__ = "0.1.0"
