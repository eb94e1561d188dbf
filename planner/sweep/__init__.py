"""Maps of many targets: a grid of targets and the table of their plans.

The grid of a sweep and each point's seed (:mod:`.grid`), its Parquet table of rows
(:mod:`.rows`). ``python -m planner.sweep`` is the command line (:mod:`planner.cli.sweep`),
on Dask.

May import :mod:`planner.api` and the layers below.
"""


from planner._compat import forward as _forward

# planner.sweep was the module now at planner.cli.sweep: its names still resolve here.
__getattr__ = _forward(__name__, "planner.cli.sweep")
