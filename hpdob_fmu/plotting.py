"""Figures without a display: matplotlib's ``pyplot`` on the Agg backend (``plt``, for every figure
of the package drawn with pyplot) and the plot of a co-simulation result (:func:`plot_result`)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import matplotlib
import numpy as np

matplotlib.use("Agg")  # before pyplot is imported: figures are written to files, no display needed
import matplotlib.pyplot as plt  # noqa: E402


def plot_result(result: np.ndarray, path: Union[str, Path], title: Optional[str] = None) -> Path:
    """One panel per component of a structured result array (columns ``<component>.<variable>``)."""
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
