"""Many runs, one way: ``paper``, ``compare`` and ``study`` hand their runs to
``engine.run_many`` over a ``pools.Pool`` (a local process pool or a Dask cluster), and
every run goes through ``engine.run_one`` into its folder (``running.job.run_into``)."""
