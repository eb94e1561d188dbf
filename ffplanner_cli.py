"""The ``ffplanner`` command: ``ffplanner solve|replay|export|sweep|figures|map ARGS``.

Each command runs its ``python -m`` module as ``python -m`` does (:func:`runpy.run_module` as
``__main__``): ``ffplanner solve ARGS`` is ``python -m planner.solve ARGS``, with the same
options, output and exit codes, and the ``python -m`` commands stay. ``ffplanner --version``
prints the version ``result.json`` records (:func:`planner.core.version.package_version`).

This module sits outside ``planner`` and ``viz``, above both (pyproject.toml installs it as the
console script): ``planner`` never imports ``viz``, and naming the commands by module here keeps
even a dynamic import of ``viz`` out of ``planner``. ``ffplanner solve`` holds SIGINT and SIGTERM
before anything slow is imported, as ``python -m planner.solve`` does
(:func:`planner.cli.interrupts.hold_startup_signals`).
"""

from __future__ import annotations

import runpy
import sys

#: Command -> (the module ``python -m`` runs, what it does).
COMMANDS = {
    "solve": ("planner.solve", "plan (docs/cli.md)"),
    "replay": ("viz.replay", "the 3-D scene of a result or a sweep"),
    "export": ("planner.export", "the motion of a result as CSV or JointTrajectory JSON"),
    "sweep": ("planner.sweep", "plan every target of a grid"),
    "figures": ("viz.figures", "the figures of results"),
    "map": ("viz.map", "the map of a sweep folder"),
}
EXIT_BAD_INPUT = 2


def usage() -> str:
    """The text of ``ffplanner --help``."""
    width = max(map(len, COMMANDS))
    lines = ["usage: ffplanner COMMAND [ARGS ...]   (ffplanner COMMAND --help: its options)", "",
             "Motion planning for free-floating space manipulators.", "", "commands:"]
    lines += [f"  {name:<{width}}  python -m {module}: {what}"
              for name, (module, what) in COMMANDS.items()]
    lines += ["", "options:", "  -h, --help  this text", "  --version   print the version"]
    return "\n".join(lines)


def run_command(name: str, args: list) -> int:
    """Run the command ``name`` with ``args`` as ``python -m`` would; return its exit code."""
    module = COMMANDS[name][0]
    if name == "solve":
        from planner.cli.interrupts import hold_startup_signals

        hold_startup_signals()  # as planner/solve/__main__.py: before the slow imports
    saved = sys.argv
    sys.argv = [f"ffplanner {name}", *args]
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:  # every command ends this way
        if exc.code is None or isinstance(exc.code, int):
            return exc.code or 0
        print(exc.code, file=sys.stderr)
        return 1
    finally:
        sys.argv = saved
    return 0


def main(argv=None) -> int:
    """Entry point of the console script; ``argv`` without the program name."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(usage(), file=sys.stderr)
        return EXIT_BAD_INPUT
    first, rest = argv[0], argv[1:]
    if first in ("-h", "--help"):
        print(usage())
        return 0
    if first == "--version":
        from planner.core.version import package_version

        print(f"ffplanner {package_version()}")
        return 0
    if first not in COMMANDS:
        print(f"error: unknown command '{first}'; commands: {', '.join(COMMANDS)} (see "
              "ffplanner --help)", file=sys.stderr)
        return EXIT_BAD_INPUT
    return run_command(first, rest)


if __name__ == "__main__":
    sys.exit(main())
