"""Analysis of the DOb and HPDOb: transfer functions, closed-loop poles, stability maps, report.

- :mod:`.transfer`: z-domain transfer functions on the exact discrete nominal plant, eq. (9), (20):
  disturbance -> estimation error / estimate, measurement noise -> estimate, frequency responses,
  Nyquist and RMS noise gains.
- :mod:`.closed_loop`: the loop real plant + observer + PD controller (docs/design.md sections 3-4) as a
  matrix ``x_cl(k+1) = M x_cl(k)``, for the Gauss-Seidel and the Jacobi schedule.
- :mod:`.stability`: spectral-radius maps and the stability boundary in the ``(g, Jn/J)`` plane.
- :mod:`.plots`, :mod:`.report`: figures and the ``hpdob-fmu analyze`` report.
"""

from importlib import import_module

# Public name -> submodule; imported on first use, so that importing one submodule (or the package,
# as the command line does) does not load matplotlib and every other submodule's dependencies.
_EXPORTS = {
    "AnalysisSetup": "report",
    "DiscreteTF": "transfer",
    "LoopSpec": "closed_loop",
    "NOISE_CHANNELS": "transfer",
    "SCHEDULES": "closed_loop",
    "closed_loop_matrix": "closed_loop",
    "compute_report": "report",
    "critical_gain": "stability",
    "critical_ratio": "stability",
    "error_tf": "transfer",
    "estimate_tf": "transfer",
    "fast_mode_radius": "closed_loop",
    "frequency_grid": "transfer",
    "frequency_response": "transfer",
    "noise_tf": "transfer",
    "nyquist_gain": "transfer",
    "paper_configurations": "closed_loop",
    "predictor_tf": "transfer",
    "rms_gain": "transfer",
    "spectral_radii": "closed_loop",
    "spectral_radius": "closed_loop",
    "stability_boundary": "stability",
    "stability_map": "stability",
    "write_report": "report",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """A public name, imported from its submodule on first use."""
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
