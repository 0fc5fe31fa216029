"""The names of the schedules that close the loop (docs/design.md section 4), declared once for every
layer that takes one: the monolithic loop, the closed-loop analysis, the sweeps, the master and the CLI.

``gauss-seidel`` (the paper's zero-delay digital controller) and ``jacobi`` (every component reads
the outputs of ``t_k``, then all step) are the two orders of calls that every simulator here
knows.  ``clocked`` and ``scheduled`` drive FMI 3.0 clocked FMUs (Event Mode, Scheduled Execution;
docs/clocks.md); only the master runs them, and they close the zero-delay loop of ``gauss-seidel``
without a convention on call order, so the monolithic loop runs them as ``gauss-seidel``.
"""

SCHEDULES = ("gauss-seidel", "jacobi")
"""The two orders of calls that close the loop."""
CLOCK_SCHEDULES = ("clocked", "scheduled")
"""The schedules that tick FMI 3.0 input clocks (the master's :mod:`hpdob_fmu.cosim.clocks`)."""
MASTER_SCHEDULES = SCHEDULES + CLOCK_SCHEDULES
"""Every schedule of the master (``hpdob-fmu simulate --schedule``)."""
