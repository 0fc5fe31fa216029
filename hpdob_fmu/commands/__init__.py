"""One module per CLI command; each exposes ``register(subparsers)`` (see :mod:`hpdob_fmu.cli`)."""
