"""Files on disk: the one way to write a file whole (``atomic``) and, one module per
format, the writers and readers of a run's results:

- ``csv``: ``results.csv``, fmpy's layout (``CsvStream``, ``write_csv``, ``read_csv``);
- ``parquet``: ``results.parquet`` (``ParquetStream``, ``write_parquet``, ``read_parquet``);
- ``npz``: ``results.npz`` (``write_columns``, ``write_npz``, ``read_npz``);
- ``strings``: ``strings.csv``, the String outputs (``write_strings``, ``read_strings``);
- ``folder``: a run folder read back whatever its format (``RunFolder``,
  ``read_results``), every reader giving ``(names, rows)`` the same way.

Nothing here imports the FMI layer, the master or the formation: a results file is
read without them."""
