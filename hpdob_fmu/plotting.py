"""Figures without a display: matplotlib's pyplot on the Agg backend (:func:`pyplot`, for every
figure of the package) and the plot of a co-simulation result (:func:`plot_result`)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import numpy as np


def pyplot():
    """``matplotlib.pyplot`` with the Agg backend selected (no display needed)."""
    # matplotlib loads on the first figure, not with the modules that draw one: the sweep maps and
    # the paper's modules are imported by sweeps and checks that draw nothing.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_result(result: np.ndarray, path: Union[str, Path], title: Optional[str] = None) -> Path:
    """One panel per component of a structured result array (columns ``<component>.<variable>``)."""
    plt = pyplot()
    groups: dict = {}
    for name in result.dtype.names[1:]:
        groups.setdefault(name.partition(".")[0], []).append(name)
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 2.4 * len(groups)), sharex=True, squeeze=False)
    for ax, (component, names) in zip(axes[:, 0], groups.items()):
        for name in names:
            ax.plot(result["time"], result[name], label=name.partition(".")[2], linewidth=1)
        ax.set_ylabel(component)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=4)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
