"""One call computed in a forked process at low priority while this process goes on.

:func:`planner.solve.plan.optimize` runs the refine stage's start from the paper's own plan
(:func:`planner.solve.refine.paper_start`) this way during the swarm, when the swarm has worker
processes: it needs nothing from the swarm, and at nice 19 it takes the cores' idle moments (the
generations' barriers, uneven chunks) rather than the swarm's time (docs/paper-notes.md,
"Exact reach": its cost).

The child ignores SIGINT and SIGTERM (this process handles them and stops it), dies with this
process (``prctl(PR_SET_PDEATHSIG)``, as the workers of :mod:`planner.solve.parallel`), and sends
back ``(ok, value or exception)`` on a pipe. When :meth:`BackgroundCall.result` is asked and
the child has not answered yet, the child gets this process's priority back (the search that
kept it low is over; other programs busy on every core would otherwise starve it), or, where
that is not allowed, is stopped and the call made here. A call whose child died, failed, or
answered with what does not unpickle is made here too: the value is the same either way, so the
result never depends on the background.
"""

from __future__ import annotations

import multiprocessing
import os
import weakref

from planner.solve.parallel import die_with_parent, kill_processes, release_in_child, signals_held

#: Nice increment of the background process (19: the lowest priority).
NICENESS = 19


def _child(conn, function, parent: int) -> None:
    release_in_child()
    die_with_parent(parent)
    try:
        reply = (True, function())
    except Exception as exc:  # noqa: BLE001 - result() then makes the call itself
        reply = (False, exc)
    try:
        conn.send(reply)
    except Exception:  # noqa: BLE001 - parent gone, or a value that does not pickle
        pass
    conn.close()


def _set_priority(pid: int, niceness: int) -> bool:
    """Set a process's nice value (set here, by the parent: no race with the child's start)."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, niceness)
    except OSError:
        return False
    return True


class _Recompute(Exception):
    """The child's answer cannot be had: make the call here."""


class BackgroundCall:
    """``function()`` computed in a forked child while the caller goes on; a context manager.

    ``result()`` waits for it (or makes the call here, see the module); leaving the block without
    it (an exception, Ctrl-C) stops the child. Without ``fork`` (not POSIX), or when no process
    can be started, the call is simply made by ``result()``.
    """

    def __init__(self, function):
        self.function = function
        self._proc = self._conn = None

    def __enter__(self):
        if os.name != "posix":
            return self
        ctx = multiprocessing.get_context("fork")
        # signals wait until the child is started and recorded here, so that leaving the block
        # always finds it (and the child ignores them before it can receive one)
        with signals_held():
            try:
                here, there = ctx.Pipe(duplex=False)
            except OSError:  # no descriptors left: result() makes the call here
                return self
            proc = ctx.Process(target=_child, args=(there, self.function, os.getpid()),
                               daemon=True)
            try:
                proc.start()
            except (OSError, AssertionError):  # no process (limits, a daemonic caller)
                here.close()
                return self
            finally:
                there.close()  # the child holds the only write end: its death is an EOF here
            self._proc, self._conn = proc, here
            weakref.finalize(self, kill_processes, [proc])
            _set_priority(proc.pid, min(os.getpriority(os.PRIO_PROCESS, 0) + NICENESS, 19))
        return self

    def result(self):
        """The call's value (its exception raised here)."""
        reply = None
        if self._conn is not None:
            try:
                if not self._conn.poll(0):
                    self._hurry()
                reply = self._conn.recv()
            except (_Recompute, EOFError, OSError):  # gone, failed, or not to be had soon
                reply = None
            except Exception:  # noqa: BLE001 - an answer that does not unpickle
                reply = None
            finally:
                self._stop()
        if reply is None or not reply[0]:
            return self.function()  # the same call: the same value, or its exception, here
        return reply[1]

    def _hurry(self) -> None:
        """Give the unfinished child this process's priority, or give up on it."""
        if not _set_priority(self._proc.pid, os.getpriority(os.PRIO_PROCESS, 0)):
            raise _Recompute  # not allowed to raise a priority (no CAP_SYS_NICE, RLIMIT_NICE)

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
