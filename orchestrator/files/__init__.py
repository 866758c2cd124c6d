"""Files on disk: the one way to write a file whole (``atomic``) and, one module per
format, the writers and readers of a run's results."""
