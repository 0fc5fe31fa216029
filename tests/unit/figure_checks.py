"""Checks of a figure for what a reader needs without the docs (shared by the tests that render figures).

:func:`layout_problems` lists every text outside the canvas (clipped), every axis with data but no
unit, and every kind of mark without a legend entry (a line, marker or filled area without a label
must be a repeat of a labelled kind or a declared decoration, ``gid="decoration"``).
:func:`saved_figures` catches each figure as it is saved (``Figure.savefig`` wrapped).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colorbar import Colorbar
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.text import Text


def layout_problems(fig: Figure) -> list:
    """What a reader would miss in ``fig``: clipped texts, axes without units, marks without legend."""
    if not hasattr(fig.canvas, "get_renderer"):  # a bare Figure: give it the Agg canvas savefig would use
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    problems = []
    all_ticks, drawn_ticks = set(), set()  # matplotlib keeps labels of ticks outside the view, undrawn
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                all_ticks |= {id(tick.label1), id(tick.label2)}
            for tick in axis._update_ticks():
                drawn_ticks |= {id(tick.label1), id(tick.label2)}
    for text in fig.findobj(Text):
        if not text.get_visible() or not text.get_text().strip() or text.axes is not None and not text.axes.get_visible():
            continue
        if id(text) in all_ticks and id(text) not in drawn_ticks:
            continue
        box = text.get_window_extent(renderer)
        if box.x0 < -0.5 or box.y0 < -0.5 or box.x1 > width + 0.5 or box.y1 > height + 0.5:
            problems.append(f"text {text.get_text()!r} is clipped: {box} outside {width:.0f} x {height:.0f}")
    colorbar_axes = {ax for ax in fig.axes if isinstance(getattr(ax, "_colorbar", None), Colorbar)}
    labels = set()
    for legend in [ax.get_legend() for ax in fig.axes] + list(fig.legends):
        if legend is not None:
            labels |= {t.get_text() for t in legend.get_texts()}
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        if ax in colorbar_axes:
            label = ax.get_ylabel() or ax.get_xlabel()
            if "[" not in label:
                problems.append(f"colour bar without a unit: {label!r}")
            continue
        has_data = bool(ax.lines or ax.collections or ax.patches)
        for name, label in (("x", ax.get_xlabel()), ("y", ax.get_ylabel())):
            shared = getattr(ax, f"get_shared_{name}_axes")().get_siblings(ax)
            categories = name == "x" and any(isinstance(p, Rectangle) for p in ax.patches) and label
            if has_data and not categories and "[" not in label and not any("[" in getattr(o, f"get_{name}label")() for o in shared):
                problems.append(f"{ax.get_title()!r}: {name} axis without a unit: {label!r}")
        marks = [a for a in ax.lines if len(a.get_xdata()) or a.get_label()[:1] != "_"]
        marks += [c for c in ax.collections if isinstance(c, PolyCollection)]
        explained = {_kind(a) for a in marks if a.get_label() in labels}
        for artist in marks:  # unlabelled repeats of a labelled kind (the second dotted line) are explained
            label = artist.get_label()
            if artist.get_gid() == "decoration" or _kind(artist) in explained:
                continue
            problems.append(f"{ax.get_title()!r}: a {type(artist).__name__} ({label!r}) has no legend entry")
    return problems


def _kind(artist) -> tuple:
    """What tells one mark from another to a reader: a line's style, marker and colour; an area's shading."""
    if isinstance(artist, Line2D):
        return ("line", artist.get_linestyle(), artist.get_marker(), matplotlib.colors.to_hex(artist.get_color()))
    return ("area", artist.get_alpha(), artist.get_hatch())


@contextlib.contextmanager
def saved_figures(monkeypatch):
    """Within the block, ``{file name: problems}`` of every figure saved (:func:`layout_problems`)."""
    found = {}
    original = Figure.savefig

    def checked(fig, path, *args, **kwargs):
        found[Path(path).name] = layout_problems(fig)
        return original(fig, path, *args, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(Figure, "savefig", checked)
        yield found


def assert_clean(found: dict, names) -> None:
    """Exactly the figures ``names`` were saved, and none has a problem."""
    assert sorted(found) == sorted(names)
    assert {name: problems for name, problems in found.items() if problems} == {}
