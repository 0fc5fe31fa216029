"""Sweeps: many closed-loop co-simulations over a grid of parameters, their metrics and maps.

- ``spec``, ``cells``, ``run``, ``executors``, ``table``: the sweep file, its cells, running them
  (serially, on a process pool or on a Dask cluster) and the result table;
- :mod:`.dask_cluster` (the ``dask`` extra): the Dask executor, which sends the FMUs to the workers
  as bytes; :mod:`.process_cluster`: a cluster of separate ``dask`` processes on this machine;
- :mod:`.metrics`: the metric columns of one cell (errors, divergence, eigenvalue prediction);
- :mod:`.maps`: heat maps over two axes with the eigenvalue boundary, and where simulation and
  eigenvalues disagree.
"""
