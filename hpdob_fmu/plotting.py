"""Figures without a display: matplotlib's pyplot on the Agg backend (:func:`pyplot`, for every
figure of the package) and the plot of a co-simulation result (:func:`result_figure`, on a bare
Agg-backed figure, no pyplot state).

The result plot has one panel per unit, so that each axis carries one kind of quantity: positions in rad, velocities
in rad/s and torques in N.m would otherwise share an axis, and a 1 rad/s velocity flattens a
1 mrad position error to a line.  Each curve is labelled ``component.variable`` in a legend beside
the panels, drawn solid, dashed, dotted, dash-dotted in turn so that curves that coincide stay
visible.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping, Optional, Union

import numpy as np

QUANTITIES = {"rad": "position", "rad/s": "velocity", "rad/s2": "acceleration", "N.m": "torque", "s": "time"}
"""Words for the quantity of a unit, for the axis labels (any other unit is labelled by itself)."""
LINE_STYLES = ("-", "--", ":", "-.")


def pyplot():
    """``matplotlib.pyplot`` with the Agg backend selected (no display needed)."""
    # matplotlib loads on the first figure, not with the modules that draw one: the sweep maps and
    # the paper's modules are imported by sweeps and checks that draw nothing.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def axis_label(unit: str) -> str:
    """``"rad"`` -> ``"position [rad]"``; no unit -> ``"value [1]"``."""
    if not unit:
        return "value [1]"
    return f"{QUANTITIES.get(unit, 'value')} [{unit}]"


def panels_by_unit(names, units: Mapping[str, str]) -> Dict[str, List[str]]:
    """The result columns grouped by unit, in the order their units first appear."""
    groups: Dict[str, List[str]] = {}
    for name in names:
        groups.setdefault(units.get(name, ""), []).append(name)
    return groups


def result_figure(result: np.ndarray, units: Mapping[str, str], title: Optional[str] = None):
    """One panel per unit of a structured result array (``time`` first, then ``<component>.<variable>``).

    ``units`` maps a column to its unit (``""`` or absent: dimensionless or unknown); returns the
    :class:`matplotlib.figure.Figure`.
    """
    from matplotlib.figure import Figure  # loaded on the first figure, as in pyplot()

    groups = panels_by_unit(result.dtype.names[1:], units)
    fig = Figure(figsize=(10, 1.2 + 2.3 * len(groups)), layout="constrained")
    axes = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (unit, names) in zip(axes, groups.items()):
        for i, name in enumerate(names):  # line styles keep coinciding curves (q and q_true) visible
            ax.plot(result["time"], result[name], LINE_STYLES[i % len(LINE_STYLES)], label=name, linewidth=1.1)
        ax.set_ylabel(axis_label(unit))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(float(result["time"][0]), float(result["time"][-1]))
    if title:
        fig.suptitle(title)
    return fig


def plot_result(result: np.ndarray, path: Union[str, Path], title: Optional[str] = None,
                units: Optional[Mapping[str, str]] = None) -> Path:
    """:func:`result_figure` saved as a PNG at ``path``."""
    result_figure(result, units or {}, title).savefig(path, dpi=110)
    return Path(path)

