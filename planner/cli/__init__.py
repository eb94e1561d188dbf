"""The command lines and their thin outer layers.

The command lines (``python -m planner.solve``, ``planner.sweep``) and their thin outer
layers: signals, progress bars, figure writers found by entry point.

The top layer: may import anything in ``planner``, never ``viz``. Kept free of imports so
that ``python -m planner.solve`` installs its signal handler before the slow ones.
"""
