"""The check groups of the verification matrix (docs/design.md section 5), importable without the
matrix and its numpy, scipy and fmpy (the ``hpdob-fmu verify`` parser offers them as choices)."""

GROUPS = ("validate", "replay", "gauss-seidel", "jacobi", "clocked", "model-exchange", "isolated", "oracle")
GROUP_ITEMS = {"validate": 1, "replay": 2, "gauss-seidel": 3, "jacobi": 4, "clocked": 3, "model-exchange": 3,
               "isolated": 5, "oracle": 6}
"""Group -> the item of docs/design.md section 5 it checks."""
CLOCKED_GROUPS = ("validate", "clocked")
"""The groups that apply to a folder of clocked FMUs (see :mod:`hpdob_fmu.verification.matrix`)."""
