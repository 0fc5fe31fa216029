"""Analysis of the DOb and HPDOb: transfer functions, closed-loop poles, stability maps, report.

- :mod:`.transfer`: z-domain transfer functions on the exact discrete nominal plant, eq. (9), (20):
  disturbance -> estimation error / estimate, measurement noise -> estimate, frequency responses,
  Nyquist and RMS noise gains.
- :mod:`.closed_loop`: the loop real plant + observer + PD controller (docs/design.md sections 3-4) as a
  matrix ``x_cl(k+1) = M x_cl(k)``, for the Gauss-Seidel and the Jacobi schedule.
- :mod:`.stability`: spectral-radius maps and the stability boundary in the ``(g, Jn/J)`` plane.
- :mod:`.plots`, :mod:`.report`: figures and the ``hpdob-fmu analyze`` report.
"""

import importlib

# Imported on first use (PEP 562): the report and the transfer functions pull in scipy.signal and
# matplotlib, which a caller of the closed-loop matrix alone (a sweep worker) should not pay for.
_MODULES = {
    "closed_loop": ("SCHEDULES", "LoopSpec", "closed_loop_matrix", "fast_mode_radius", "paper_configurations",
                    "spectral_radii", "spectral_radius"),
    "report": ("AnalysisSetup", "compute_report", "write_report"),
    "stability": ("critical_gain", "critical_ratio", "stability_boundary", "stability_map"),
    "transfer": ("NOISE_CHANNELS", "DiscreteTF", "error_tf", "estimate_tf", "frequency_grid", "frequency_response",
                 "noise_tf", "nyquist_gain", "predictor_tf", "rms_gain"),
}
_EXPORTS = {name: module for module, names in _MODULES.items() for name in names}


def __getattr__(name: str):
    """Import the submodule that defines ``name`` on first use."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AnalysisSetup",
    "DiscreteTF",
    "LoopSpec",
    "NOISE_CHANNELS",
    "SCHEDULES",
    "closed_loop_matrix",
    "compute_report",
    "critical_gain",
    "critical_ratio",
    "error_tf",
    "estimate_tf",
    "fast_mode_radius",
    "frequency_grid",
    "frequency_response",
    "noise_tf",
    "nyquist_gain",
    "paper_configurations",
    "predictor_tf",
    "rms_gain",
    "spectral_radii",
    "spectral_radius",
    "stability_boundary",
    "stability_map",
    "write_report",
]
