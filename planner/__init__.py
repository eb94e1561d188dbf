"""Motion planning for free-floating space manipulators (see README.md).

The top-level API (:mod:`planner.api`)::

    import planner
    problem = planner.load_problem("my.toml")      # or robot="ur5"
    plan = planner.solve_problem(problem)
    plan.write("out")                              # result.json, as the command line writes it

The subpackages, bottom to top (each imports only those below it; pyproject.toml's
import-linter contract checks it): ``core``, ``optimizers``, ``model``, ``paths``, ``dynamics``,
``collision``, ``problem``, ``config``, ``solve``, ``results``, ``export``, ``api``, ``sweep``,
``cli``. docs/architecture.md follows one plan through them.

Importing :mod:`planner` does no I/O; the API's modules load on first use.
"""

from planner import _compat

_compat.install()

_API = ("load_problem", "problem_from_settings", "solve_problem", "write_plan")

__all__ = list(_API)


def __getattr__(name):
    if name in _API:
        from planner import api

        return getattr(api, name)
    raise AttributeError(f"module 'planner' has no attribute {name!r}")
