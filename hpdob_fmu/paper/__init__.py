"""The paper's simulations (section IV) through the FMUs: scenario, runs, metrics, figures, report.

- :mod:`.scenario`: the chosen scenario (inertia ratio, sensor model, metric windows), the
  monolithic-reference loop of each configuration and its stability margins.
- :mod:`.run`: every configuration through the FMUs and the master, checked against the reference.
- :mod:`.metrics`: estimation errors against the sampled and the interval-averaged nominal
  disturbance, tracking errors, the load-step response, the report's claims.
- :mod:`.figures`, :mod:`.markdown`, :mod:`.report`: figures, ``report.md`` and the pipeline
  :func:`~.report.make_paper` behind ``hpdob-fmu paper``.
"""

__all__ = ["PaperOutput", "make_paper"]

BACKENDS = ("fmu", "monolithic")
"""How the runs are made: the FMUs and the master (checked against the monolithic loop), or the monolithic loop alone."""
BACKEND_ALIASES = {"reference": "monolithic"}
"""Former backend names, still accepted."""


def __getattr__(name: str):
    """The pipeline's names, imported on first use: importing a submodule (:mod:`.scenario` alone, as the
    C model's tests do) does not load the pipeline's fmpy and matplotlib."""
    if name in __all__:
        from . import report

        return getattr(report, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
