"""Rewrite the generated block of README.md: the FMU variables tables.

Run from the repository root: ``python build_scripts/update_readme.py``. The tables come from
:mod:`hpdob_fmu.core.fmu_variables` (the one declaration of every FMU's variables); a test checks
that README.md holds exactly what this writes.
"""

from pathlib import Path

from hpdob_fmu.core.fmu_variables import README_BEGIN, README_END, markdown_tables

README = Path(__file__).resolve().parents[1] / "README.md"

if __name__ == "__main__":
    text = README.read_text()
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    README.write_text(f"{head}{README_BEGIN}\n{markdown_tables()}\n{README_END}{tail}")
    print(f"updated {README.name}")
