"""Plots of co-simulation results (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import numpy as np

from ..atomic import replaced_when_complete

PLOT_EXTENSIONS = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp")
"""The file types :func:`plot_result` writes (those of matplotlib's Agg, PDF, SVG and PS backends)."""


def plot_result(result: np.ndarray, path: Union[str, Path], title: Optional[str] = None) -> Path:
    """One panel per component of a structured result array (columns ``<component>.<variable>``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    try:
        with replaced_when_complete(path) as partial:  # never a half-written figure under its name
            fig.savefig(partial, dpi=110, format=Path(path).suffix.lstrip(".").lower() or None)
    finally:
        plt.close(fig)
    return Path(path)
