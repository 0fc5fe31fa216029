"""Offline estimation over recorded servo logs: vectorised observers (:mod:`.offline`), log formats
and chunked reading (:mod:`.log_formats`, :mod:`.logs`) and the noise report (:mod:`.noise_report`)."""
