"""Standard-library-only core of hpdob-fmu.

Everything under ``hpdob_fmu.core`` runs inside the FMUs, so it imports only the Python standard
library and uses relative imports among its own modules (the FMU build bundles this package under a
private, versioned name; see ``hpdob_fmu.fmus.pythonfmu``).  A test enforces both rules.
"""
