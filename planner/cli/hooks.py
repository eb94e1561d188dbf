"""Figure writers found by entry point: how the core reaches the pictures without importing them.

The data flows one way, planner -> viz: ``planner`` never imports ``viz``. The command line
still draws figures on request (``python -m planner.solve --plots``): the installed distribution
declares its writers as entry points of the group ``ffplanner.figures`` (pyproject.toml,
``[project.entry-points."ffplanner.figures"]``: ``plan`` for ``planner.cli.solve``, ``sweep`` for
the map ``planner.cli.sweep`` writes), and :func:`figure_writer` loads the one asked for. Another
package can supply its own by declaring the same group.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from planner.core.errors import PlannerError

#: Entry-point group of the figure writers.
GROUP = "ffplanner.figures"


def figure_writer(name: str):
    """The figure writer ``name`` of group :data:`GROUP`: ``write(results, folder)``.

    Raises
    ------
    PlannerError
        If no installed distribution declares it, or it cannot be imported.
    """
    found = [ep for ep in entry_points(group=GROUP) if ep.name == name]
    if not found:
        raise PlannerError(f"no figure writer '{name}' is installed (entry point group {GROUP}; "
                           "reinstall the package with pip install)")
    try:
        return found[0].load()
    except ImportError as exc:
        raise PlannerError(f"the figure writer '{name}' cannot be loaded ({exc})") from None
