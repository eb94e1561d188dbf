"""Configuration: TOML files to typed settings to a problem and its run options.

TOML files layered over ``configs/paper.toml`` (:mod:`.files`), their checked values
(:mod:`.values`), the typed settings (:mod:`.settings`), the one place a problem is built from
settings (:mod:`.assemble`), and the run options that travel beside the problem (:mod:`.run`).

May import :mod:`planner.problem` and the layers below it.
"""

from planner._compat import forward as _forward

# planner.config was the module now at planner.config.files: its names still resolve here.
__getattr__ = _forward(__name__, "planner.config.files")
