"""Figure writers found by entry point: how the core reaches the pictures without importing them.

The data flows one way, planner -> viz: ``planner`` never imports ``viz``. The command line
still draws figures on request (``python -m planner.solve --plots``): the installed distribution
declares its writers as entry points of the group ``ffplanner.figures`` (pyproject.toml,
``[project.entry-points."ffplanner.figures"]``: ``plan`` for ``planner.cli.solve``, ``sweep`` for
the map ``planner.cli.sweep`` writes), and :func:`figure_writer` loads the one asked for. Another
package can supply its own by declaring the same group.

A ``plan`` writer is called ``write(results, folder)``; ``--format`` and ``--dpi`` reach it as the
keywords ``format=`` (one of :data:`FIGURE_FORMATS`) and ``dpi=`` (within :data:`FIGURE_DPI`),
bound with :func:`functools.partial`, and only when the command line sets them, so that a writer
without them keeps working where they are not asked for.
"""

from __future__ import annotations

import functools
import inspect
from importlib.metadata import entry_points

from planner.core.errors import PlannerError

#: Entry-point group of the figure writers.
GROUP = "ffplanner.figures"

#: Figure formats a plan writer takes (``viz.plots.FORMATS``; checked before the search).
FIGURE_FORMATS = ("png", "pdf", "svg")

#: Least and greatest ``dpi`` a plan writer takes [dots per inch] (``viz.plots.DPI_RANGE``).
FIGURE_DPI = (10, 1200)


def check_figure_options(format=None, dpi=None) -> dict:
    """The figure options set (``format``, ``dpi``; None: the writer's default), checked.

    Returns
    -------
    dict
        The keywords to bind to the writer: only those not None.

    Raises
    ------
    PlannerError
        If ``format`` is not one of :data:`FIGURE_FORMATS` or ``dpi`` not an integer within
        :data:`FIGURE_DPI`, naming the value and the accepted ones.
    """
    options = {}
    if format is not None:
        if format not in FIGURE_FORMATS:
            raise PlannerError(f"--format must be one of {', '.join(FIGURE_FORMATS)}, "
                               f"got '{format}'")
        options["format"] = format
    if dpi is not None:
        low, high = FIGURE_DPI
        try:
            value = int(dpi)
        except (TypeError, ValueError):
            raise PlannerError(f"--dpi must be an integer, got '{dpi}'") from None
        if not low <= value <= high:
            raise PlannerError(f"--dpi must be from {low} to {high}, got {value}")
        options["dpi"] = value
    return options


def figure_writer(name: str, **options):
    """The figure writer ``name`` of group :data:`GROUP`: ``write(results, folder)``.

    Parameters
    ----------
    name : str
        The entry point's name (``plan``, ``sweep``).
    **options
        Keywords bound to the writer (``format=``, ``dpi=`` of :func:`check_figure_options`);
        none by default.

    Raises
    ------
    PlannerError
        If no installed distribution declares it, it cannot be imported, or it does not take
        the ``options``.
    """
    found = [ep for ep in entry_points(group=GROUP) if ep.name == name]
    if not found:
        raise PlannerError(f"no figure writer '{name}' is installed (entry point group {GROUP}; "
                           "reinstall the package with pip install)")
    try:
        writer = found[0].load()
    except ImportError as exc:
        raise PlannerError(f"the figure writer '{name}' cannot be loaded ({exc})") from None
    if not options:
        return writer
    try:
        inspect.signature(writer).bind([], "folder", **options)
    except TypeError:
        raise PlannerError(f"the figure writer '{name}' ({found[0].value}) does not take "
                           f"{', '.join(options)}") from None
    except ValueError:  # no signature to inspect (a builtin): let the call decide
        pass
    return functools.partial(writer, **options)
