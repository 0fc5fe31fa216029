"""The native flavour's build: C sources generated from the one declaration, compiled into FMI 2.0
and FMI 3.0 Co-Simulation FMUs (:mod:`.fmu`, :mod:`.codegen`, :mod:`.model_description`,
:mod:`.toolchain`)."""
