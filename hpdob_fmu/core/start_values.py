"""Start values a build gives its FMUs in place of the declared defaults (``build --parameters``).

Empty here: every FMU starts from :data:`.parameters.DEFAULTS`.  A build with a parameter values
file writes this module again into the FMU's private bundle, with ``STARTS = {FMU name: {parameter:
value}}``, so that the bundled :data:`.fmu_variables.FMUS`, the slave's own defaults and its
validators all carry the user's values.
"""

STARTS: dict = {}
