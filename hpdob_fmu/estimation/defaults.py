"""Defaults of the chunked log reader, in a module of their own so that the command line can quote
them without importing the readers (numpy, scipy, pyarrow, polars)."""

# Rows per chunk: the working set is about 600 bytes a row of a chunk, whatever the log's length.
DEFAULT_CHUNK_ROWS = 1 << 16
# |t_k - (t_0 + k Ts)| <= TIME_TOLERANCE * Ts (plus the round-off of t_k itself).
TIME_TOLERANCE = 1e-6
