"""One module per CLI subcommand, each with ``run(args) -> exit code``.

A command checks its options first and imports the library it calls inside ``run``: a wrong option
is reported in one line without importing USD, Mitsuba or Dask.
"""
