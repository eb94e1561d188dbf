"""The command lines and their thin outer layers.

``python -m planner.solve`` (:mod:`.solve`) and ``python -m planner.sweep`` (:mod:`.sweep`), with
the signals (:mod:`.interrupts`), the progress bars (:mod:`.progress`) and the figure writers
found by entry point (:mod:`.hooks`).

The top layer: may import anything in ``planner``, never ``viz``. Kept free of imports so
that ``python -m planner.solve`` installs its signal handler before the slow ones.
"""
