"""Sweeps: many closed-loop co-simulations over a grid (and random samples) of FMU parameters.

A sweep file (TOML, :mod:`.spec`) names a system, the stop time and the axes; :mod:`.cells`
expands it into cells (one full set of parameter values each); :mod:`.run` co-simulates one cell
through the FMUs, reusing a worker's FMU instances across cells; :mod:`.executors` runs the cells
serially, on a local process pool or on a Dask cluster; :mod:`.table` writes one row per cell as
cells finish (CSV, then Parquet) and reads it back; :mod:`.metrics` turns one cell's result into
the table's metric columns and :mod:`.maps` draws them.  ``hpdob-fmu sweep`` is the command.
"""
