"""Matplotlib figures of the analysis: stability maps, error and noise magnitudes.

Figures are built on :class:`matplotlib.figure.Figure` directly (Agg canvas, no pyplot state), so
they can be made in tests, servers and worker processes alike.  Each function takes numbers that
:mod:`.report` computed and returns the figure; the caller saves it.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

OBSERVER_TITLES = {0: "DOb", 1: "HPDOb1", 2: "HPDOb2"}


def stability_map_figure(
    gains: np.ndarray,
    ratios: np.ndarray,
    radii: Mapping[str, Mapping[int, np.ndarray]],
    fast_radii: Mapping[str, Mapping[int, np.ndarray]],
    boundaries: Mapping[str, Mapping[int, np.ndarray]],
    boundary_ratios: np.ndarray,
    marked_gains: Sequence[float] = (0.15, 0.25, 0.35),
) -> Figure:
    """Stability over ``(g, Jn/J)``, one panel per schedule and observer, with the boundary.

    The colour is the fast-mode (observer-loop) radius, which shows the damping of the observer
    loop; the black line is the contour ``spectral radius = 1`` (the PD poles near ``z = 1`` keep
    the spectral radius of every stable loop near 0.9995, so it does not colour well).  A legend
    below the panels names every mark.

    Parameters
    ----------
    gains, ratios : numpy.ndarray
        Grid axes (``g`` of eq. 21, ``Jn/J``).
    radii, fast_radii : mapping
        ``radii[schedule][order]``: spectral radius, shape ``(len(ratios), len(gains))``;
        ``fast_radii`` likewise for the modes away from ``z = 1``.
    boundaries : mapping
        ``boundaries[schedule][order]``: critical gains at ``boundary_ratios`` (``inf``/``nan`` = none).
    boundary_ratios : numpy.ndarray
    marked_gains : sequence of float
        Gains drawn as dotted vertical lines (the paper's 0.15, 0.25, 0.35).
    """
    schedules = list(radii)
    orders = sorted(next(iter(radii.values())))
    fig = Figure(figsize=(4.2 * len(orders), 3.6 * len(schedules)), layout="constrained")
    axes = fig.subplots(len(schedules), len(orders), squeeze=False, sharex=True, sharey=True)
    norm = TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=2.0)
    mesh = None
    for row, schedule in enumerate(schedules):
        for col, order in enumerate(orders):
            ax = axes[row][col]
            ax.set_facecolor("0.8")
            fast = np.asarray(fast_radii[schedule][order], dtype=float)
            colour = np.ma.masked_less(np.clip(fast, 0.0, 2.0), 1e-9)  # grey: no fast mode (g Jn/J tiny)
            mesh = ax.pcolormesh(gains, ratios, colour, cmap="RdBu_r", norm=norm, shading="nearest")
            if np.any(colour.mask):
                ax.fill_between([], [], color="0.8", label="no fast mode (g Jn/J near 0)")
            ax.contour(gains, ratios, radii[schedule][order], levels=[1.0], colors="k", linewidths=0.8)
            ax.plot([], [], "-", color="k", linewidth=0.8, label="spectral radius = 1 (stability boundary)")
            g_crit = np.asarray(boundaries[schedule][order], dtype=float)
            finite = np.isfinite(g_crit)
            ax.plot(g_crit[finite], np.asarray(boundary_ratios)[finite], "o", ms=2.5, color="gold",
                    linestyle="none", label="critical gain (bisection)")
            for k, g in enumerate(marked_gains):
                ax.axvline(g, color="0.3", ls=":", lw=0.8,
                           label=f"the paper's gains g = {', '.join(f'{m:g}' for m in marked_gains)}" if not k else None)
            ax.axhline(1.0, color="0.3", ls="--", lw=0.6, label="Jn = J (exact nominal inertia)")
            ax.set_yscale("log")
            ax.set_title(f"{OBSERVER_TITLES.get(order, f'order {order}')}, {schedule} schedule", fontsize=10)
            if row == len(schedules) - 1:
                ax.set_xlabel("observer gain g (g_p = g_o = g) [1]")
            if col == 0:
                ax.set_ylabel("Jn / J (nominal / real inertia) [1]")
    fig.colorbar(mesh, ax=axes, label="fast-mode radius |z| (observer loop; > 1 unstable) [1]", shrink=0.8)
    handles: dict = {}
    for ax in np.ravel(axes):
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle("Closed-loop stability over the observer gain and the inertia ratio (eigenvalues)", fontsize=11)
    return fig


def magnitude_figure(
    frequencies: np.ndarray,
    curves: Mapping[str, np.ndarray],
    title: str,
    ylabel: str,
) -> Figure:
    """Magnitudes (dB) of frequency responses, one curve per label, log frequency axis up to Nyquist."""
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.subplots()
    for label, response in curves.items():
        ax.semilogx(frequencies, 20.0 * np.log10(np.maximum(np.abs(response), 1e-300)), label=label)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def noise_figure(
    frequencies: np.ndarray,
    curves: Mapping[str, Mapping[str, np.ndarray]],
) -> Figure:
    """``|T_hat/N|`` for noise on ``q`` and on ``qd`` (two panels); ``curves[channel][label]``."""
    fig = Figure(figsize=(11.0, 4.2), layout="constrained")
    axes = fig.subplots(1, len(curves), squeeze=False)[0]
    units = {"q": "N.m/rad", "qd": "N.m/(rad/s)"}
    for ax, (channel, by_label) in zip(axes, curves.items()):
        for label, response in by_label.items():
            ax.semilogx(frequencies, 20.0 * np.log10(np.maximum(np.abs(response), 1e-300)), label=label)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(f"|tau_hat / noise on {channel}| [dB re 1 {units.get(channel, '')}]")
        ax.set_title(f"measurement noise on {channel} -> estimate")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return fig
