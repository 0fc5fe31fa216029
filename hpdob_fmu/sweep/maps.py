"""Heat maps of sweep metrics over two axes, the eigenvalue boundary over them, and disagreements.

Input is the result table (one row per cell, :mod:`.table`) in any form that maps a column name to
an array: a dict of numpy arrays, a polars or a pyarrow table.  An axis is a column
(``"observer.g_o"``, ``"plant.coulomb"``), a ratio of two columns (``"observer.Jn/plant.J"``), or one
of the aliases :data:`AXIS_ALIASES`: ``"gain"`` (the observer's ``g``, or ``g_o`` of an HPDOb) and
``"Jn/J"`` (``observer.Jn / plant.J``, or the controller's ``Jn`` without an observer).

A map shows one metric on the grid of the distinct values of the two axes.  Cells that share a point
of the plane (other axes: seeds, friction, ...) are reduced to their worst case: the largest error,
the earliest divergence, stable only if every one is.  Cells that diverged or were refused in the
co-simulation are greyed out and marked with a cross (on the ``t_divergence`` map they carry their
time and the bounded ones are white), points without a result are dark grey with a dot.  Where the
two verdicts differ a red ring marks a point the eigenvalues call unstable but the co-simulation
kept bounded, a red square the reverse.

The eigenvalue boundary drawn over a map is :func:`hpdob_fmu.analysis.stability.stability_boundary`,
``g_crit(Jn/J)``, when the axes are the gain and ``Jn/J`` and every other parameter it depends on
is the same in all cells (with ``g_p = g_o`` for an HPDOb); otherwise it is the level ``1`` of the
cells' own ``eig_spectral_radius`` (a contour between cell centres).

Disagreement: a cell is *unstable in simulation* when its status is ``diverged`` or ``refused`` or it
has a finite ``t_divergence``, *unstable by the eigenvalues* when ``eig_stable`` is false.
:func:`disagreement` counts the four combinations (failed cells apart) and lists the cells where
they differ.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import ParameterError
from ..plotting import pyplot
from .metrics import METRIC_COLUMNS, STOPPED, observer_order

Columns = Dict[str, np.ndarray]

AXIS_ALIASES = {"Jn/J": ("observer.Jn/plant.J", "controller.Jn/plant.J"),
                "gain": ("observer.g", "observer.g_o")}
"""Axis names that stand for the first of their columns (or column ratios) present in the table."""

GAIN_COLUMNS = ("observer.g", "observer.g_o", "observer.g_p")
"""Columns that are the gain of :func:`~hpdob_fmu.analysis.stability.stability_boundary` (with ``g_p = g_o``)."""

MAP_METRICS = ("rms_tracking_error", "max_tracking_error", "rms_estimation_error_sampled",
               "rms_estimation_error_mean", "t_divergence", "eig_fast_radius")
"""Metrics that :func:`write_maps` draws by default."""

UNITS = {"rms_tracking_error": "rad", "max_tracking_error": "rad", "rms_estimation_error_sampled": "N.m",
         "rms_estimation_error_mean": "N.m", "t_divergence": "s", "eig_spectral_radius": "",
         "eig_fast_radius": "", "eig_stable": ""}

LOG_SCALE = ("rms_tracking_error", "max_tracking_error", "rms_estimation_error_sampled",
             "rms_estimation_error_mean")
"""Metrics drawn on a logarithmic colour scale (they span decades over a plane)."""

LOWER_IS_WORSE = ("t_divergence", "eig_stable")
"""Metrics whose worst case over cells at one point is the smallest (the others: the largest)."""

BOUNDARY_RATIOS = 40
"""Ratios ``Jn/J`` at which the analytic boundary curve is evaluated over the plane's range."""
BOUNDARY_RTOL = 1e-6
"""Relative tolerance of each boundary gain (the bisection of :func:`~hpdob_fmu.analysis.critical_gain`)."""


def columns_of(table: Any) -> Columns:
    """The table (dict of arrays, polars or pyarrow table) as ``{column: numpy array}``."""
    if hasattr(table, "column_names") and hasattr(table, "column"):  # pyarrow.Table
        return {name: np.asarray(table.column(name).to_numpy(zero_copy_only=False)) for name in table.column_names}
    if hasattr(table, "columns") and hasattr(table, "get_column"):  # polars.DataFrame
        return {name: table.get_column(name).to_numpy() for name in table.columns}
    return {str(name): np.asarray(values) for name, values in dict(table).items()}


def axis_values(columns: Columns, axis: str) -> Tuple[str, np.ndarray]:
    """``(resolved name, values as float)`` of an axis (module docstring).

    Raises
    ------
    ParameterError
        If the axis names no column of the table (the message lists the ones it has).
    """
    if axis in columns:  # a column, e.g. the one the sweep writes for each named axis
        return axis, np.asarray(columns[axis], dtype=float)
    for name in AXIS_ALIASES.get(axis, (axis,)):
        parts = name.split("/")
        if all(p in columns for p in parts) and len(parts) in (1, 2):
            values = np.asarray(columns[parts[0]], dtype=float)
            if len(parts) == 2:
                values = values / np.asarray(columns[parts[1]], dtype=float)
            return name, values
    parameters = sorted(c for c in columns if "." in c)
    raise ParameterError(f"axis = {axis!r} is not a column of the table, a ratio 'a/b' of two, nor one of "
                         f"{sorted(AXIS_ALIASES)} it can resolve; its parameter columns are {parameters}")


def simulated_unstable(columns: Columns) -> np.ndarray:
    """Cells that diverged or were refused in the co-simulation, or crossed a divergence bound."""
    status = np.asarray(columns["status"]).astype(str)
    t_div = np.asarray(columns["t_divergence"], dtype=float)
    return np.isin(status, STOPPED) | np.isfinite(t_div)


def failed(columns: Columns) -> np.ndarray:
    """Cells the runner recorded as failed (no numerical result)."""
    return np.asarray(columns["status"]).astype(str) == "failed"


def eig_stable(columns: Columns) -> np.ndarray:
    """``eig_stable`` as booleans (CSV tables hold it as text)."""
    values = np.asarray(columns["eig_stable"])
    if values.dtype.kind in "USO":
        return np.isin(values.astype(str), ("True", "true", "1", "1.0"))
    return values.astype(bool)


class Plane(NamedTuple):
    """One metric on the grid of two axes: ``values[i, j]`` at ``(x[j], y[i])`` (NaN where no cell)."""

    x_axis: str
    y_axis: str
    x: np.ndarray
    y: np.ndarray
    values: np.ndarray
    unstable: np.ndarray  # some cell at the point diverged or was refused in the co-simulation
    empty: np.ndarray  # no cell with a result at the point (none, or all failed)


def plane(columns: Columns, x_axis: str, y_axis: str, metric: str) -> Plane:
    """``metric`` over the two axes, reduced to the worst case per point (module docstring)."""
    if metric not in columns:
        raise ParameterError(f"metric = {metric!r} is not a column of the table; metrics: "
                             f"{[m for m in METRIC_COLUMNS if m in columns]}")
    x_name, xv = axis_values(columns, x_axis)
    y_name, yv = axis_values(columns, y_axis)
    values = eig_stable(columns).astype(float) if metric == "eig_stable" else np.asarray(columns[metric], float)
    x, xi = np.unique(xv, return_inverse=True)
    y, yi = np.unique(yv, return_inverse=True)
    keep = ~failed(columns)
    index = (yi[keep], xi[keep])
    out = np.full((y.size, x.size), np.nan)
    worst = np.fmin if metric in LOWER_IS_WORSE else np.fmax  # both ignore NaN (no divergence, no observer)
    worst.at(out, index, values[keep])
    unstable = np.zeros((y.size, x.size), dtype=bool)
    np.logical_or.at(unstable, index, simulated_unstable(columns)[keep])
    empty = np.ones((y.size, x.size), dtype=bool)
    empty[index] = False
    return Plane(x_name, y_name, x, y, out, unstable, empty)


def _constant(columns: Columns, name: str) -> Optional[float]:
    if name not in columns:
        return None
    values = np.unique(np.asarray(columns[name], dtype=float))
    return float(values[0]) if values.size == 1 else None


def _is_gain(columns: Columns, values: np.ndarray) -> bool:
    """Whether an axis's values are the observer gain (a column named so, or an axis that sets it)."""
    return any(c in columns and np.array_equal(values, np.asarray(columns[c], float)) for c in GAIN_COLUMNS)


def _is_ratio(columns: Columns, values: np.ndarray) -> bool:
    """Whether an axis's values are the observer's ``Jn / plant.J`` (to round-off)."""
    if "observer.Jn" not in columns or "plant.J" not in columns:
        return False
    ratio = np.asarray(columns["observer.Jn"], float) / np.asarray(columns["plant.J"], float)
    return bool(np.allclose(values, ratio, rtol=1e-12, atol=0.0))


def eigen_boundary(columns: Columns, pl: Plane, observer_fmu: Optional[str]) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """The analytic boundary ``(ratios, g_crit)`` over the plane when it applies (module docstring), else None.

    The curve is in the plane's coordinates: ``(g_crit, ratio)`` when the gain is the x axis.
    """
    from ..analysis.stability import stability_boundary

    order = observer_order(observer_fmu)
    if order is None:
        return None
    x, y = axis_values(columns, pl.x_axis)[1], axis_values(columns, pl.y_axis)[1]
    gain_on_x = _is_gain(columns, x) and _is_ratio(columns, y)
    if not (gain_on_x or (_is_gain(columns, y) and _is_ratio(columns, x))):
        return None
    if order and not np.array_equal(np.asarray(columns["observer.g_p"], float), np.asarray(columns["observer.g_o"], float)):
        return None
    if not np.allclose(np.asarray(columns["controller.Jn"], float), np.asarray(columns["observer.Jn"], float)) or \
            not np.allclose(np.asarray(columns["controller.bn"], float), np.asarray(columns["observer.bn"], float)):
        return None
    fixed = {}
    for key, name in (("J", "plant.J"), ("b", "plant.b"), ("bn", "observer.bn"), ("Ts", "controller.Ts"),
                      ("Kp", "controller.Kp"), ("Kd", "controller.Kd")):
        fixed[key] = _constant(columns, name)
        if fixed[key] is None:
            return None
    schedules = np.unique(np.asarray(columns["schedule"]).astype(str))
    if schedules.size != 1:
        return None
    ratio_values, gain_values = (pl.y, pl.x) if gain_on_x else (pl.x, pl.y)
    r = np.linspace(ratio_values.min(), ratio_values.max(), BOUNDARY_RATIOS)
    g = stability_boundary(order, r, schedule=str(schedules[0]), g_min=min(0.01, float(gain_values.min())),
                           rtol=BOUNDARY_RTOL, **fixed)
    return (g, r) if gain_on_x else (r, g)


class Disagreement(NamedTuple):
    """Counts of cells by (simulation, eigenvalues) verdict, and the cells where they differ."""

    both_stable: int
    both_unstable: int
    only_simulation_unstable: int  # diverged in co-simulation, eigenvalues say stable
    only_eigen_unstable: int  # eigenvalues say unstable, the co-simulation stayed bounded
    failed: int
    cells: List[int]  # rows of the table where the two disagree

    @property
    def total(self) -> int:
        return self.both_stable + self.both_unstable + self.only_simulation_unstable + self.only_eigen_unstable

    @property
    def agreement(self) -> float:
        """Share of the cells with a result where both verdicts agree (NaN if there is none)."""
        return (self.both_stable + self.both_unstable) / self.total if self.total else math.nan


def disagreement(columns: Columns) -> Disagreement:
    """Compare the co-simulation's and the eigenvalues' verdict per cell (module docstring)."""
    sim, eig, gone = simulated_unstable(columns), ~eig_stable(columns), failed(columns)
    ok = ~gone
    differ = ok & (sim != eig)
    return Disagreement(int(np.sum(ok & ~sim & ~eig)), int(np.sum(ok & sim & eig)), int(np.sum(ok & sim & ~eig)),
                        int(np.sum(ok & ~sim & eig)), int(np.sum(gone)), [int(k) for k in np.flatnonzero(differ)])


def _format(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return "-" if math.isnan(value) else f"{float(value):.4g}"
    return str(value)


def disagreement_markdown(table: Any, axes: Sequence[str] = (), title: str = "Simulation against eigenvalues",
                          max_cells: int = 20) -> str:
    """:func:`disagreement` as markdown: the counts, then up to ``max_cells`` disagreeing cells."""
    columns = columns_of(table)
    d = disagreement(columns)
    lines = [f"## {title}", "",
             "| | eigenvalues stable | eigenvalues unstable |", "|---|---|---|",
             f"| co-simulation stable | {d.both_stable} | {d.only_eigen_unstable} |",
             f"| co-simulation diverged or refused | {d.only_simulation_unstable} | {d.both_unstable} |", "",
             f"{d.total} cells with a result, {d.failed} failed; the verdicts agree on "
             f"{d.both_stable + d.both_unstable} ({_format(100 * d.agreement)} %)."]
    if d.cells:
        shown = [axis_values(columns, a) for a in axes]
        header = ["cell_id"] + [name for name, _ in shown] + ["status", "t_divergence", "eig_spectral_radius"]
        lines += ["", f"Cells where they disagree ({min(len(d.cells), max_cells)} of {len(d.cells)}):", "",
                  "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for k in d.cells[:max_cells]:
            row = [columns["cell_id"][k] if "cell_id" in columns else k] + [v[k] for _, v in shown]
            row += [columns["status"][k], columns["t_divergence"][k], columns["eig_spectral_radius"][k]]
            lines.append("| " + " | ".join(_format(v) for v in row) + " |")
    return "\n".join(lines) + "\n"


METRIC_TITLES = {
    "rms_tracking_error": "RMS tracking error", "max_tracking_error": "largest tracking error",
    "rms_estimation_error_sampled": "RMS estimation error (sampled tau_dn)",
    "rms_estimation_error_mean": "RMS estimation error (interval mean)",
    "t_divergence": "time of divergence", "eig_spectral_radius": "spectral radius (eigenvalues)",
    "eig_fast_radius": "fast-mode radius |z| (eigenvalues)", "eig_stable": "stable by the eigenvalues (1 = yes)",
}
"""Words for the metric columns, for titles and colour bars."""

NO_VALUE = "0.85"
"""Cell colour where a map has no value because the co-simulation diverged or was refused (every map)."""
BOUNDED = "white"
"""Cell colour of the ``t_divergence`` map where the co-simulation stayed bounded to the end."""
NO_RESULT = "0.55"
"""Cell colour where no cell at a point has a result (failed, or not run), with a black dot (every map)."""
NO_RESULT_LABEL = "no result (cell failed or not run)"
MARKS = "tab:red"
"""Colour of the marks of the verdicts: crosses, rings, squares, the boundary."""


def metric_label(metric: str) -> str:
    """``"rms_tracking_error"`` -> ``"RMS tracking error [rad]"`` (dimensionless: ``[1]``)."""
    return f"{METRIC_TITLES.get(metric, metric)} [{UNITS.get(metric, '') or '1'}]"


def axis_label(axis: str) -> str:
    """An axis in words with its unit: ``"observer.Jn/plant.J"`` -> ``"Jn/J (nominal / real inertia) [1]"``."""
    if axis in ("Jn/J", "observer.Jn/plant.J", "controller.Jn/plant.J"):
        return "Jn/J (nominal / real inertia) [1]"
    if axis == "gain":
        return "observer gain [1]"
    if axis in GAIN_COLUMNS:
        return f"observer gain {axis.partition('.')[2]} [1]"
    units = [_declared_unit(part) for part in axis.split("/")]
    if None in units:
        return axis
    unit = units[0] if len(units) == 1 else ("1" if units[0] == units[1] else f"{units[0]}/({units[1]})")
    return f"{axis} [{unit or '1'}]"


def _declared_unit(column: str) -> Optional[str]:
    """The unit the FMU declaration gives a ``component.variable`` column (the first FMU that has it)."""
    from ..core.fmu_variables import FMUS

    name = column.partition(".")[2]
    for declaration in FMUS.values():
        for v in declaration.variables:
            if v.name == name:
                return v.unit
    return None


def draw(ax, pl: Plane, metric: str, boundary: Optional[Tuple[np.ndarray, np.ndarray]] = None,
         eig_radius: Optional[Plane] = None, colorbar: bool = True, norm=None):
    """Draw one plane on a matplotlib axis: the heat map, the verdicts' marks, the boundary.

    The colours mean the same on every map: the metric's colour scale; grey (:data:`NO_VALUE`)
    where the co-simulation diverged or was refused, so that the metric has no value there (on the
    ``t_divergence`` map those cells carry their time, and the cells that stayed bounded to the end
    are white); a red cross marks every diverged point; a dark grey cell with a black dot is a
    point without a result.
    ``boundary`` is :func:`eigen_boundary`'s curve; without it the level 1 of ``eig_radius`` is
    drawn.  ``norm`` (a matplotlib norm) fixes the colour scale, e.g. to share it between maps.
    Every mark carries a legend label: :func:`legend` lists them.
    """
    from matplotlib import colormaps, colors

    divergence = metric == "t_divergence"
    shown = np.where(pl.unstable & (not divergence), np.nan, pl.values)
    finite = shown[np.isfinite(shown)]
    if norm is None and metric in LOG_SCALE and finite.size and finite.min() > 0:
        norm = colors.LogNorm(vmin=finite.min(), vmax=finite.max())
    cmap = colormaps["viridis"].with_extremes(bad=BOUNDED if divergence else NO_VALUE)
    x_edges, y_edges = _edges(pl.x), _edges(pl.y)
    mesh = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(shown), cmap=cmap, norm=norm, shading="flat")
    if np.any(pl.empty):
        ax.pcolormesh(x_edges, y_edges, np.ma.masked_where(~pl.empty, np.zeros(pl.empty.shape)),
                      cmap=colors.ListedColormap([NO_RESULT]), shading="flat")
        ax.fill_between([], [], color=NO_RESULT, label=NO_RESULT_LABEL)  # with the dot below: one legend entry
    if divergence and np.any(~pl.unstable & ~pl.empty):
        ax.fill_between([], [], color=BOUNDED, edgecolor="0.5", label="bounded to the end (no divergence)")
    elif not divergence and np.any(pl.unstable):
        ax.fill_between([], [], color=NO_VALUE, label="no value: diverged or refused")
    ii, jj = np.nonzero(pl.unstable)
    if ii.size:
        ax.plot(pl.x[jj], pl.y[ii], "x", color=MARKS, markersize=4, linestyle="none",
                label="diverged (co-simulation)")
    ii, jj = np.nonzero(pl.empty)
    if ii.size:
        ax.plot(pl.x[jj], pl.y[ii], ".", color="k", markersize=2, linestyle="none", label=NO_RESULT_LABEL)
    if eig_radius is not None:  # where the two verdicts differ
        with np.errstate(invalid="ignore"):
            eig_unstable = eig_radius.values >= 1.0
        for where, marker, label in (
                (eig_unstable & ~pl.unstable & ~pl.empty, "o", "unstable by the eigenvalues, bounded in co-simulation"),
                (~eig_unstable & pl.unstable, "s", "stable by the eigenvalues, diverged in co-simulation")):
            ii, jj = np.nonzero(where)
            if ii.size:
                ax.plot(pl.x[jj], pl.y[ii], marker, markerfacecolor="none", markeredgecolor=MARKS, markersize=7,
                        linestyle="none", label=label)
    if boundary is not None:
        bx, by = boundary
        keep = np.isfinite(bx) & np.isfinite(by)
        ax.plot(bx[keep], by[keep], "-", color="white", linewidth=2.2, gid="decoration")  # a halo on dark cells
        ax.plot(bx[keep], by[keep], "--", color=MARKS, linewidth=1.2, label="eigenvalue boundary (|z| = 1)")
    elif eig_radius is not None and eig_radius.x.size > 1 and eig_radius.y.size > 1:
        ax.contour(eig_radius.x, eig_radius.y, eig_radius.values, levels=[1.0], colors=MARKS,
                   linestyles="--", linewidths=1.2)
        ax.plot([], [], "--", color=MARKS, linewidth=1.2, label="eigenvalue boundary (|z| = 1, between cells)")
    ax.set_xlim(x_edges[[0, -1]])
    ax.set_ylim(y_edges[[0, -1]])
    ax.set_xlabel(axis_label(pl.x_axis))
    ax.set_ylabel(axis_label(pl.y_axis))
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label=metric_label(metric))
    return mesh


def legend(fig, axes: Sequence[Any], columns: int = 2) -> None:
    """One legend below the figure with every distinct mark of ``axes`` (the labels :func:`draw` gives)."""
    handles: Dict[str, List[Any]] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            kinds = handles.setdefault(label, [])
            if type(handle) not in map(type, kinds):  # a cell colour and its dot: drawn as one entry
                kinds.append(handle)
    if handles:
        fig.legend([h[0] if len(h) == 1 else tuple(h) for h in handles.values()], list(handles),
                   loc="outside lower center", ncol=columns, fontsize=8)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres (half-way between neighbours; a single centre gets +-5 %).

    Positive centres keep positive edges: an outer half-cell that would reach zero or below (two
    values far apart) stops at half its centre.
    """
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        half = 0.05 * abs(c[0]) or 0.5
        return np.array([c[0] - half, c[0] + half])
    middle = 0.5 * (c[1:] + c[:-1])
    first = c[0] - (middle[0] - c[0])
    if c[0] > 0 and first <= 0:
        first = 0.5 * c[0]
    return np.concatenate([[first], middle, [c[-1] + (c[-1] - middle[-1])]])


def write_maps(table: Any, dest: Path, axes: Sequence[str], metrics: Optional[Sequence[str]] = None,
               observer_fmu: Optional[str] = None, log: Optional[Any] = None) -> List[Path]:
    """One heat map per metric over ``axes`` with the eigenvalue boundary, and ``disagreement.md``.

    ``dest`` receives ``map_<metric>.png`` for each metric (default :data:`MAP_METRICS`, those the
    table has) and ``disagreement.md``; returns the written paths.  ``observer_fmu`` (or the
    table's ``observer_fmu`` column) selects the analytic boundary of that observer; ``log`` (a
    callable) receives each map's path as it is written.
    """
    if len(axes) != 2:
        raise ParameterError(f"axes = {list(axes)!r} must name exactly two axes")
    columns = columns_of(table)
    if observer_fmu is None and "observer_fmu" in columns:
        names = np.unique(np.asarray(columns["observer_fmu"]).astype(str))
        observer_fmu = str(names[0]) if names.size == 1 and names[0] not in ("", "None") else None
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    radius = plane(columns, axes[0], axes[1], "eig_spectral_radius")
    boundary = eigen_boundary(columns, radius, observer_fmu)
    written = []
    for metric in metrics or [m for m in MAP_METRICS if m in columns]:
        pl = plane(columns, axes[0], axes[1], metric)
        fig, ax = plt.subplots(figsize=(6.4, 5.6), layout="constrained")
        draw(ax, pl, metric, boundary, radius)
        ax.set_title(METRIC_TITLES.get(metric, metric) + (f", {observer_fmu}" if observer_fmu else ""), fontsize=10)
        legend(fig, [ax])
        path = dest / f"map_{metric}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
        if log is not None:  # a map takes a second or two: say each as it is written
            log(str(path))
    path = dest / "disagreement.md"
    path.write_text(disagreement_markdown(columns, axes), encoding="utf-8")
    written.append(path)
    return written


def spec_axes(spec) -> List[str]:
    """The map axes a sweep file suggests: its first two grid axes (else random ones), by name."""
    axes = [axis.name for axis in tuple(spec.axes) + tuple(spec.random)]
    return axes[:2]


def write_sweep_maps(spec_path: Path, dest: Path, axes: Optional[Sequence[str]] = None,
                     metrics: Optional[Sequence[str]] = None, log: Optional[Any] = None) -> List[Path]:
    """The maps of the sweep run from ``spec_path`` into ``dest`` (its table), into ``dest/maps``.

    ``axes`` default to :func:`spec_axes`; the observer's FMU, for the analytic boundary, is the
    one of the sweep's ``observer`` component.
    """
    from . import table
    from .spec import load

    spec = load(spec_path)
    axes = list(axes) if axes else spec_axes(spec)
    if len(axes) != 2:
        raise ParameterError(f"{spec_path}: axes = {axes!r}: a map needs exactly two axes")
    unknown = [m for m in metrics or () if m not in METRIC_COLUMNS]
    if unknown:
        raise ParameterError(f"metrics = {unknown!r} are not metric columns; they are {list(METRIC_COLUMNS)}")
    return write_maps(table.read(dest), Path(dest) / "maps", axes, metrics, spec.components.get("observer"), log)
