"""Monte Carlo campaigns on Dask (issue 8): spec, SQLite store, worker, runner, analysis.

Nothing heavy is imported here: ``formation-dfd campaign --help`` stays fast.
"""
