"""The reference plane of the paper report: each observer over (gain x Jn/J), co-simulated.

Three sweeps (``models/sweeps/<name>.toml``, written from :data:`SWEEPS` by
``python build_scripts/write_sweeps.py``; a test checks the committed files) run the paper's
scenario (:mod:`hpdob_fmu.loop.configurations`) with the observer gain (``g``, or
``g_p = g_o``) on :data:`GAINS` and the nominal-to-real inertia ratio ``Jn/J`` (the observer's and
the controller's ``Jn``) on :data:`RATIOS`.  :func:`run_plane` runs them through the native FMI 2.0
FMUs on the local process pool (:func:`hpdob_fmu.sweep.driver.run_sweep`), and :func:`plane_figure`
draws the interval-mean estimation error and the tracking error over the plane for the DOb and both
HPDObs side by side, with the eigenvalue boundary of :mod:`hpdob_fmu.analysis.stability`.

The plane is coarse on purpose: 10 x 15 cells per observer, 450 runs of the full 8 s, which the
native FMUs run in under a minute on 2 cores (docs/sweeps.md gives the measured time); the
PythonFMU flavour would need about half an hour, so without a C compiler the plane is skipped and
the report says so.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple

from ..plotting import pyplot

GAINS = (0.05, 0.5, 10)
"""``linspace`` of the observer gain: ``g`` of the DOb, ``g_p = g_o`` of the HPDObs."""
RATIOS = (1.0, 8.0, 15)
"""``linspace`` of ``Jn/J``: the observer's and the controller's nominal inertia over the plant's ``J``."""

SWEEPS: Dict[str, Tuple[str, str, Tuple[str, ...]]] = {
    "dob": ("dob_g0.15", "conventional DOb", ("observer.g",)),
    "hpdob1": ("hpdob1_g0.15", "HPDOb1", ("observer.g_p", "observer.g_o")),
    "hpdob2": ("hpdob2_g0.15", "HPDOb2", ("observer.g_p", "observer.g_o")),
}
"""Reference sweep name -> (configuration whose system it sweeps, label, parameters of the gain axis)."""

OBSERVER_FMUS = {"dob": "ConventionalDOb", "hpdob1": "HPDOb1", "hpdob2": "HPDOb2"}
PLANE_METRICS = ("rms_estimation_error_mean", "rms_tracking_error")
"""The two rows of the paper figure."""
AXES = ("gain", "Jn/J")


def sweep_text(name: str, stop_time: Optional[float] = None, gains: Optional[Sequence] = None,
               ratios: Optional[Sequence] = None) -> str:
    """The TOML of the reference sweep ``name`` (the committed file for the defaults:
    :data:`GAINS`, :data:`RATIOS`, the scenario's stop time)."""
    from ..loop.configurations import STOP_TIME

    system, label, parameters = SWEEPS[name]
    stop_time = STOP_TIME if stop_time is None else stop_time
    gains = GAINS if gains is None else gains
    ratios = RATIOS if ratios is None else ratios
    gain_names = " = ".join(p.split(".")[1] for p in parameters)
    n = int(gains[2]) * int(ratios[2])
    listed = ", ".join(f'"{p}"' for p in parameters)
    return "\n".join([
        f"# Reference sweep: the {label} on the paper's scenario over the plane (observer gain x Jn/J),",
        f"# {gain_names} from {gains[0]:g} to {gains[1]:g}, the nominal-to-real inertia ratio Jn/J from "
        f"{ratios[0]:g} to {ratios[1]:g}",
        f"# (observer and controller share Jn); {n} cells of {stop_time:g} s each.  Written by "
        "build_scripts/write_sweeps.py.",
        f"# Run: hpdob-fmu sweep models/sweeps/{name}.toml --dest DIR",
        f'system = "{system}"',
        f"stop_time = {float(stop_time)!r}",
        "",
        "[[axis]]",
        'name = "gain"',
        f"parameters = [{listed}]",
        f"linspace = [{float(gains[0])!r}, {float(gains[1])!r}, {int(gains[2])}]",
        "",
        "[[axis]]",
        'name = "Jn/J"',
        'parameters = ["observer.Jn", "controller.Jn"]',
        'times = "plant.J"',
        f"linspace = [{float(ratios[0])!r}, {float(ratios[1])!r}, {int(ratios[2])}]",
        "",
    ])


def write_sweep_files(dest: Path, **kwargs) -> List[Path]:
    """Write ``<name>.toml`` of every reference sweep into ``dest`` (``kwargs``: :func:`sweep_text`)."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in SWEEPS:
        path = dest / f"{name}.toml"
        path.write_text(sweep_text(name, **kwargs), encoding="utf-8")
        paths.append(path)
    return paths


class PlaneRun(NamedTuple):
    """The reference plane as run: one result table per sweep (``None`` when it was skipped)."""

    tables: Dict[str, object]  # name -> polars DataFrame (hpdob_fmu.sweep.table.read)
    cells: int
    seconds: float
    flavour: str
    workers: Optional[int]
    skipped: Optional[str]  # why the plane was not run, else None


def native_fmus(dest: Path, fmu_dir: Optional[Path], log: Callable[[str], None]) -> Tuple[Optional[Path], str]:
    """A folder of native FMI 2.0 FMUs: ``fmu_dir`` if it holds them, else built into ``dest``.

    Returns ``(None, why)`` when they cannot be built here.
    """
    from ..core.errors import HpdobError
    from ..fmus import flavours

    if fmu_dir is not None:
        try:
            if flavours.detect(Path(fmu_dir)) == "native2":
                return Path(fmu_dir).resolve(), ""
        except HpdobError:
            pass
    folder = Path(dest) / "fmus_native"
    if folder.is_dir() and any(folder.glob("*.fmu")):
        return folder.resolve(), ""
    log(f"building the native FMI 2.0 FMUs into {folder} for the reference plane")
    try:
        return flavours.build("native2", folder).resolve(), ""
    except HpdobError as error:
        return None, str(error)


def run_plane(dest: Path, fmu_dir: Optional[Path], stop_time: Optional[float] = None, workers: Optional[int] = None,
              log: Callable[[str], None] = print) -> PlaneRun:
    """Write and run the three reference sweeps into ``dest/<name>/`` (module docstring).

    Cells already in a table are skipped (the sweep's resume).
    """
    from ..sweep import table
    from ..sweep.driver import CellsFailed, run_sweep

    started = time.perf_counter()
    dest = Path(dest)
    folder, why = native_fmus(dest, fmu_dir, log)
    if folder is None:
        log(f"reference plane skipped: {why}")
        return PlaneRun({}, 0, 0.0, "", workers, f"no native FMUs ({why})")
    tables, cells = {}, 0
    for path in write_sweep_files(dest, stop_time=stop_time):
        name = path.stem
        log(f"reference plane: {name}")
        outcome = run_sweep(path, dest / name, workers=workers, fmu_dir=folder, progress=False, log=log)
        if outcome.failures:  # a plane with holes is no result; the tables keep what completed
            raise CellsFailed(f"reference plane {name}: {outcome.failure_summary()}")
        tables[name] = table.read(outcome.csv)
        cells += outcome.cells
    return PlaneRun(tables, cells, time.perf_counter() - started, "native2", workers, None)


def plane_figure(plane: PlaneRun, path: Path) -> Path:
    """Estimation error (interval mean) and tracking error over the plane, DOb | HPDOb1 | HPDOb2.

    One colour scale per row, shared by the three observers; crosses mark the cells that diverged
    in the co-simulation, the dashed line is the eigenvalue boundary.
    """
    import numpy as np
    from matplotlib import colors

    from ..sweep import maps

    plt = pyplot()
    names = [n for n in SWEEPS if n in plane.tables]
    columns = {n: maps.columns_of(plane.tables[n]) for n in names}
    fig, axes = plt.subplots(len(PLANE_METRICS), len(names), figsize=(4.0 * len(names) + 1.0, 3.9 * len(PLANE_METRICS) + 0.6),
                             squeeze=False, sharex=True, sharey=True, layout="constrained")
    radii = {n: maps.plane(columns[n], *AXES, "eig_spectral_radius") for n in names}
    boundaries = {n: maps.eigen_boundary(columns[n], radii[n], OBSERVER_FMUS[n]) for n in names}
    for row, metric in enumerate(PLANE_METRICS):
        planes = {n: maps.plane(columns[n], *AXES, metric) for n in names}
        shown = np.concatenate([np.where(p.unstable, np.nan, p.values).ravel() for p in planes.values()])
        shown = shown[np.isfinite(shown) & (shown > 0)]
        norm = colors.LogNorm(vmin=shown.min(), vmax=shown.max()) if shown.size else None
        mesh = None
        for col, n in enumerate(names):
            ax = axes[row, col]
            mesh = maps.draw(ax, planes[n], metric, boundaries[n], radii[n], colorbar=False, norm=norm)
            ax.set_title(f"{SWEEPS[n][1]}: {maps.METRIC_TITLES[metric]}", fontsize=9)
            if row < len(PLANE_METRICS) - 1:
                ax.set_xlabel("")
            if col:
                ax.set_ylabel("")
        if mesh is not None:
            fig.colorbar(mesh, ax=list(axes[row]), label=maps.metric_label(metric))
    maps.legend(fig, list(axes.ravel()), columns=3)
    fig.suptitle(f"Robustness over the (gain, Jn/J) plane: {plane.cells} co-simulated cells", fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plane_section(plane: PlaneRun, figure: Optional[Path], dest: Path) -> List[str]:
    """The report's section on the reference plane: size, time, agreement per observer."""
    import os

    from ..sweep import maps

    lines = ["## Robustness over the (gain, Jn/J) plane", ""]
    if plane.skipped:
        return lines + [f"Not run: {plane.skipped}. `hpdob-fmu sweep models/sweeps/dob.toml --dest DIR` runs "
                        "the plane with whatever FMUs can be built.", ""]
    g0, g1, ng = GAINS
    r0, r1, nr = RATIOS
    lines += [f"Each observer co-simulated over {ng} gains from {g0:g} to {g1:g} x {nr} ratios Jn/J from {r0:g} to "
              f"{r1:g} ({plane.cells} cells, {plane.flavour} FMUs, local process pool, {plane.seconds:.0f} s). "
              "The eigenvalue boundary is the linearised loop's (no disturbance, no sensor model); a cell is "
              "unstable in the co-simulation when it crossed a divergence bound or an FMU refused a step "
              "(docs/sweeps.md).", "",
              "| observer | cells | both stable | both unstable | only co-simulation unstable | "
              "only eigenvalues unstable | agreement |", "|---|---|---|---|---|---|---|"]
    for name, t in plane.tables.items():
        d = maps.disagreement(maps.columns_of(t))
        lines.append(f"| {SWEEPS[name][1]} | {d.total} | {d.both_stable} | {d.both_unstable} | "
                     f"{d.only_simulation_unstable} | {d.only_eigen_unstable} | {100 * d.agreement:.1f} % |")
    lines.append("")
    if figure is not None:
        lines += [f"![{figure.name}]({os.path.relpath(figure, dest)})", "",
                  "Interval-mean estimation error (top) and tracking error (bottom) over the plane; grey with "
                  "a cross: diverged in the co-simulation; dashed: the eigenvalue stability boundary; a ring: "
                  "unstable by the eigenvalues but bounded in the co-simulation (a square: the reverse).", ""]
    return lines
