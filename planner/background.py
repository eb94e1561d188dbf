"""One call computed in a forked process at low priority while this process goes on.

:func:`planner.plan.optimize` runs the refine stage's start from the paper's own plan
(:func:`planner.refine.paper_start`) this way during the swarm: it needs nothing from the swarm,
and at nice 19 it takes the cores' idle moments (the generations' barriers, uneven chunks)
rather than the swarm's time. On the paper case with 2 workers that takes about 0.4 s off the
exact-reach plan (docs/paper-notes.md, "Exact reach": its cost).

The child ignores SIGINT and SIGTERM (this process handles them and stops it), dies with this
process (``prctl(PR_SET_PDEATHSIG)``, as the workers of :mod:`planner.parallel`), and sends
back ``(ok, value or exception)`` on a pipe. A call whose process died without an answer is
made here instead, so the result never depends on the background.
"""

from __future__ import annotations

import multiprocessing
import os
import signal

from .parallel import die_with_parent, signals_ignored

#: Nice increment of the background process (19: the lowest priority).
NICENESS = 19


def _child(conn, function, parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    die_with_parent(parent)
    try:
        os.nice(NICENESS)
    except OSError:  # pragma: no cover - not allowed here: run at the same priority
        pass
    try:
        reply = (True, function())
    except Exception as exc:  # noqa: BLE001 - raised in the parent by result()
        reply = (False, exc)
    try:
        conn.send(reply)
    except Exception:  # noqa: BLE001 - parent gone, or a value that does not pickle
        pass
    conn.close()


class BackgroundCall:
    """``function()`` computed in a forked child while the caller goes on; a context manager.

    ``result()`` waits for it (or computes it here if the child could not answer); leaving the
    block without it (an exception, Ctrl-C) stops the child. Without ``fork`` (not POSIX), or
    when no process can be started, the call is simply made by ``result()``.
    """

    def __init__(self, function):
        self.function = function
        self._proc = self._conn = None

    def __enter__(self):
        if os.name == "posix":
            ctx = multiprocessing.get_context("fork")
            here, there = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(there, self.function, os.getpid()),
                               daemon=True)
            try:
                with signals_ignored(signal.SIGINT, signal.SIGTERM):  # the child inherits it
                    proc.start()
            except OSError:  # no process to be had (limits): result() computes it here
                here.close()
                return self
            finally:
                there.close()  # the child holds the only write end: its death is an EOF here
            self._proc, self._conn = proc, here
        return self

    def result(self):
        """The call's value (its exception raised here)."""
        reply = None
        if self._conn is not None:
            try:
                reply = self._conn.recv()
            except (EOFError, OSError):  # died without answering: computed here below
                reply = None
            finally:
                self._stop()
        if reply is None:
            return self.function()
        ok, value = reply
        if not ok:
            raise value
        return value

    def _stop(self) -> None:
        if self._proc is not None:
            if self._proc.is_alive():
                self._proc.kill()  # it ignores SIGTERM
            self._proc.join()
            self._conn.close()
        self._proc = self._conn = None

    def __exit__(self, exc_type, exc, tb):
        self._stop()
        return False
