"""``python -m planner.export``: the command line of :mod:`planner.export.formats`."""

from planner.export.formats import main

raise SystemExit(main())
