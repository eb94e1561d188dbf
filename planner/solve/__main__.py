"""``python -m planner.solve``: the command line of :mod:`planner.cli.solve`."""

from planner.cli.interrupts import hold_startup_signals

hold_startup_signals()  # before the slow imports below

from planner.cli.solve import main  # noqa: E402

raise SystemExit(main())
