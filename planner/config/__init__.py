"""Configuration: TOML files to typed settings to a problem.

Configuration: TOML files layered over ``configs/paper.toml``, their checked values, the typed
settings, the one function that builds a problem from settings (:mod:`.assemble`), and the run
options that travel beside the problem (:mod:`.run`).

May import :mod:`planner.problem` and the layers below it.
"""

from planner._compat import forward as _forward

# planner.config was the module now at planner.config.files: its names still resolve here.
__getattr__ = _forward(__name__, "planner.config.files")
