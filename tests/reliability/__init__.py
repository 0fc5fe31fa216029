"""Reliability tests: a package, so that its conftest is not imported as the top-level
``conftest`` module that the other test folders import from."""
