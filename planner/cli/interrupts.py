"""SIGINT, SIGTERM and SIGHUP in the command line: stop the search once, never lose the plan.

The first signal stops the search (the optimizers turn the ``KeyboardInterrupt`` it raises into
an "interrupted" result with the best plan so far); once the plan is being saved, and after the
first signal, signals are only recorded, so a second Ctrl-C 20 ms after the first cannot lose a
plan. SIGHUP (the terminal closed) is handled as SIGTERM. The command line exits with
``128 + signum`` (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP).
"""

from __future__ import annotations

import contextlib
import signal
import threading

#: Signals received while the libraries load (``python -m planner.solve`` only, through
#: :func:`hold_startup_signals`). They are recorded, not raised: a KeyboardInterrupt inside
#: numpy's import turns into an ImportError traceback. The command acts on them once the imports
#: are done.
STARTUP_SIGNALS: list[int] = []
#: The signals a command handles: Ctrl-C, kill, and the terminal closing (where it exists).
SIGNALS = (signal.SIGINT, signal.SIGTERM, *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else []))


def hold_startup_signals() -> None:
    """Record :data:`SIGNALS` in :data:`STARTUP_SIGNALS` until a command installs its own."""
    for signum in SIGNALS:
        signal.signal(signum, lambda signum, frame: STARTUP_SIGNALS.append(signum))


class Interrupts:
    """Handler of :data:`SIGNALS`: the first signal stops the search, later ones are recorded.

    While ``armed`` the first signal raises ``KeyboardInterrupt`` (which the optimizers turn into
    an "interrupted" result with the best plan so far); once the plan is being saved, or after
    the first signal, signals are only recorded, so a second Ctrl-C cannot lose the plan.
    """

    def __init__(self):
        self.signum = None
        self.armed = True

    def __call__(self, signum, frame):
        """The signal handler."""
        first = self.signum is None
        if first:
            self.signum = signum
        if first and self.armed:
            raise KeyboardInterrupt

    @property
    def name(self) -> str:
        """Name of the first signal received (``"SIGINT"``), or ``""``."""
        return "" if self.signum is None else signal.Signals(self.signum).name

    @contextlib.contextmanager
    def installed(self):
        """Handle :data:`SIGNALS` in this block (main thread only)."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {sig: signal.signal(sig, self) for sig in SIGNALS}
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


@contextlib.contextmanager
def signals_deferred():
    """Record :data:`SIGNALS` in this block instead of acting on them; yield the record.

    For starting something a ``KeyboardInterrupt`` must not tear in half (a Dask cluster: a
    signal inside its start was lost or left an atexit traceback). SIGINT is also blocked in this
    thread, so the processes and threads started here begin with it blocked (a Ctrl-C reaches the
    whole process group) and a Ctrl-C meanwhile waits for the end of the block, where it is
    recorded too. The caller acts on the signals in the list once the block is done.
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    previous = {sig: signal.signal(sig, lambda signum, frame: received.append(signum))
                for sig in SIGNALS}
    mask = (signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            if hasattr(signal, "pthread_sigmask") else None)
    try:
        yield received
    finally:
        if mask is not None:  # a held Ctrl-C is delivered here, to the recording handler
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
