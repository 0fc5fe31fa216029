"""Co-simulation: SSP systems (:mod:`.system`), their resolution (:mod:`.plan`), the fixed-step
master over FMPy (:mod:`.master`) and result files (:mod:`.results`)."""
