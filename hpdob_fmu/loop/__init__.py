"""The paper's closed loop in Python, without FMUs: the seven configurations of its section IV
(:mod:`.configurations`, which the SSP files, the sweeps and the paper report are written from) and the
monolithic simulator that closes the loop in one Python loop over the core (:mod:`.monolithic`), against
which every master and importer is compared."""
