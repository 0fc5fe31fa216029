"""The verification matrix of docs/design.md section 5 as a library (:mod:`.matrix`, run by
``hpdob-fmu verify``) and the runs of an FMU in a fresh virtual environment (:mod:`.isolation`)."""
