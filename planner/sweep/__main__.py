"""``python -m planner.sweep``: the command line of :mod:`planner.cli.sweep`."""

from planner.cli.sweep import main

raise SystemExit(main())
