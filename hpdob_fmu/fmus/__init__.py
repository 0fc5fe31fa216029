"""Building the FMUs: the PythonFMU flavour (:mod:`.pythonfmu`), the native C flavour
(:mod:`.native`: code generation from the one declaration, model descriptions, toolchain, assembly)
and the list of flavours with how to build or find each (:mod:`.flavours`)."""
