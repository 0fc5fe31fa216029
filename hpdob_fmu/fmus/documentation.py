"""``documentation/index.html`` of an FMU, from its declaration and the FMU runtime's timing constants.

Every flavour's page has the same parts: the summary, the variables table and the equations of
the declaration (:mod:`hpdob_fmu.core.fmu_variables`), the timing policy with the tolerance the
FMUs apply (``STEP_RTOL`` of ``fmu_src/timing.py``, imported), and what the FMU does with a bad
parameter, a refused step and its state.  A flavour gives its own two paragraphs (how it runs and
how it reports errors) to :func:`page`; nothing is patched afterwards.
"""

from __future__ import annotations

import html

from ..core import fmu_variables
from .runtime import runtime_module


def timing_paragraph(fixed_step: bool) -> str:
    """The timing policy of a fixed-step or a continuous FMU, as HTML text."""
    if not fixed_step:
        return "Continuous: any positive communication step, contiguous in time; outputs change only in doStep."
    step_rtol = runtime_module("timing").STEP_RTOL
    return ("Fixed-step discrete: one doStep is one sample; the communication step must be Ts (within "
            f"a relative {step_rtol:g}) and the communication points t_start + k Ts, "
            "k = 0, 1, 2, ... in order (with fmpy: <code>--output-interval Ts</code>; a bare "
            "<code>fmpy simulate</code> runs at Ts). Outputs change only in doStep.")


def page(declaration: fmu_variables.FmuDeclaration, intro: str, errors: str) -> str:
    """The page of ``declaration``; ``intro`` (what the FMU is and runs on) and ``errors`` (how it
    reports a refusal) are the flavour's HTML paragraphs, ``<p>...</p>``."""
    esc = html.escape
    rows = "\n".join(
        f"<tr><td><code>{esc(v.name)}</code></td><td>{v.causality}</td><td>{v.type}</td>"
        f"<td>{'' if v.causality == 'output' else esc(str(v.start))}</td><td>{esc(v.unit)}</td>"
        f"<td>{esc(fmu_variables.bound_text(v))}</td><td>{esc(v.description)}</td></tr>"
        for v in declaration.variables
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(declaration.name)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:auto}}td,th{{border:1px solid #ccc;padding:2px 6px}}
table{{border-collapse:collapse}}</style></head><body>
<h1>{esc(declaration.name)}</h1>
{intro}
<h2>Variables</h2>
<table><tr><th>name</th><th>causality</th><th>type</th><th>start</th><th>unit</th><th>bounds</th>
<th>description</th></tr>
{rows}
</table>
<h2>Equations</h2>
<pre>{esc(declaration.equations)}</pre>
<h2>Timing and errors</h2>
<p>{timing_paragraph(declaration.fixed_step)}</p>
{errors}
<p>FMU state (get/set/serialize) covers every variable and all internal state; fmi2Reset is supported;
instances in one process are independent.</p>
</body></html>
"""
