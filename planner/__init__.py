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

Importing :mod:`planner` does no I/O; the API's modules load on first use. ``planner.__version__``
is the version ``result.json`` records; the package ships type hints (``py.typed``).
"""

from planner import _compat

_compat.install()

_API = ("load_problem", "problem_from_settings", "solve_problem", "write_plan")

__all__ = [*_API, "__version__"]


def __getattr__(name: str):
    if name in _API:
        from planner import api

        return getattr(api, name)
    if name == "__version__":  # read on first use: importing planner does no I/O
        from planner.core.version import package_version

        return package_version()
    raise AttributeError(f"module 'planner' has no attribute {name!r}")


def __dir__() -> list:
    """The API and the subpackages, for ``dir(planner)`` and tab completion."""
    dunders = [name for name in globals() if name.startswith("__")]
    return sorted({*dunders, *__all__, *_SUBPACKAGES})


#: The subpackages, bottom to top.
_SUBPACKAGES = ("core", "optimizers", "model", "paths", "dynamics", "collision", "problem",
                "config", "solve", "results", "export", "api", "sweep", "cli")
