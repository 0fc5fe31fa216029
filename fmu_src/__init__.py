"""The FMU sources: one slave per FMU (``<Name>.py``) and the runtime they share.

Installed as :mod:`hpdob_fmu.fmu_src` (``setup.py`` maps this folder into the package), so that a
wheel carries everything ``hpdob-fmu build`` needs and the standard-library runtime modules can be
imported and tested without building an FMU: :mod:`.timing` (communication-step policies and their
tolerances), :mod:`.fmi_states` (the FMI 2.0 Co-Simulation state machine as one table) and
:mod:`.pythonfmu_fixes` (PythonFMU 0.7.0 workarounds).  :mod:`.plumbing` (the slave base) and the
slaves run only inside an FMU's private bundle, which :mod:`hpdob_fmu.fmus.pythonfmu` assembles; this file
is not bundled (the bundle writes its own ``__init__``).
"""
