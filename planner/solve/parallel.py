"""Evaluate an objective over worker processes.

:class:`ParallelObjective` with ``workers`` = k evaluates every batch in k processes: it starts
k - 1 worker processes once (with the ``fork`` start method they inherit the objective and
nothing is pickled; with ``spawn`` it is sent once), splits each batch into k contiguous chunks,
sends k - 1 of them and evaluates the first itself while they work. (An idle worker's core takes
a while to wake after its chunk is sent: the calling process, busy with its own chunk meanwhile,
hides that.) A batch too small to give every process :data:`MIN_CHUNK_ROWS` rows is split into
fewer chunks, and one under twice that is evaluated here alone (the refine's 19-row gradients:
split, their round trips would cost more than the rows). Every row is evaluated the same way
whatever chunk it lands in, so results do not depend on the number of workers; all randomness
stays in the optimizer, in the main process.

Each worker is a loop over one duplex pipe: receive a chunk, send back its values. A call costs
two pipe messages per worker instead of a ``multiprocessing.Pool`` round trip through its task
and result threads, which for a 40-particle generation would cost more than the evaluation
itself.

Workers ignore SIGINT and SIGTERM: the main process handles them (it stops the search, saves the
best plan and stops the workers). Workers exit when the main process is gone, however it died:
each worker closes the pipe ends it inherited from the main process (so its ``recv`` sees EOF once
the main process's end closes), asks Linux for SIGKILL when its parent dies
(``prctl(PR_SET_PDEATHSIG)``) and, as a fallback elsewhere, polls ``os.getppid()`` every second.

The worker count is capped (:func:`max_workers`): a few per core, and few enough that their pipes
fit under the open-file limit.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import multiprocessing
import os
import signal
import sys
import threading
import weakref

import numpy as np

#: Workers per usable core at most.
WORKERS_PER_CORE = 4
#: File descriptors each worker costs the main process (its pipe end and process sentinel,
#: with a margin).
FDS_PER_WORKER = 3
#: Descriptors kept free for everything else (the output files, Python, Pinocchio).
RESERVED_FDS = 64
#: Rows each process gets at least: a smaller batch is evaluated here alone (a chunk's round
#: trip costs more than evaluating so few rows beside the others).
MIN_CHUNK_ROWS = 16
#: Seconds between two parent checks of an idle worker.
PARENT_POLL_S = 1.0
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); check it is alive."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no usable libc
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(0)


def _worker(conn, objective, parent: int, inherited=()) -> None:
    """Worker loop: evaluate the chunks received on ``conn`` until ``None`` arrives.

    ``inherited`` are the main process's pipe ends this (forked) worker received a copy of; they
    are closed first, so that ``conn`` sees EOF when the main process's end closes.
    """
    release_in_child()
    for other in inherited:
        other.close()
    die_with_parent(parent)
    while True:
        try:
            while not conn.poll(PARENT_POLL_S):
                if os.getppid() != parent:
                    return
            x = conn.recv()
        except (EOFError, OSError):
            return
        if x is None:
            return
        try:
            if isinstance(x, tuple):  # (method name, rows): see ParallelObjective.method
                name, x = x
                reply = (True, getattr(objective, name)(x))
            else:
                reply = (True, objective(x))
        except Exception as exc:  # noqa: BLE001 - sent back and raised in the main process
            reply = (False, exc)
        try:
            conn.send(reply)
        except OSError:  # the main process is gone
            return
        except Exception as exc:  # noqa: BLE001 - e.g. an exception that does not pickle
            try:
                conn.send((False, RuntimeError(f"{type(exc).__name__}: {exc}")))
            except OSError:
                return


#: The signals the main process handles and its children ignore (SIGHUP: a closed terminal
#: reaches the whole process group).
HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM,
                   *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else []))


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM back in this block (main thread): delivered at its end, not lost.

    For starting forked children: they begin with both blocked (the mask is inherited) and call
    :func:`release_in_child` once they ignore them, so a signal arriving meanwhile reaches
    neither the child nor the void, and this process's handler gets it when the block ends.
    Without ``pthread_sigmask``, or off the main thread, the signals are ignored instead.
    """
    if threading.current_thread() is not threading.main_thread() or \
            not hasattr(signal, "pthread_sigmask"):
        with signals_ignored(*HANDLED_SIGNALS):
            yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, HANDLED_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def release_in_child() -> None:
    """In a child started under :func:`signals_held`: ignore SIGINT and SIGTERM, then unblock."""
    for sig in HANDLED_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, HANDLED_SIGNALS)


@contextlib.contextmanager
def signals_ignored(*signums):
    """Ignore the signals ``signums`` in this block (main thread only).

    E.g. while starting processes that must not get the user's Ctrl-C: they inherit it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in signums}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def kill_processes(procs) -> None:
    """SIGKILL and reap the processes of ``procs`` still alive."""
    for proc in procs:
        if proc.is_alive():
            proc.kill()
            proc.join()


def default_workers() -> int:
    """Number of usable cores."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def max_workers() -> int:
    """The most worker processes allowed.

    :data:`WORKERS_PER_CORE` per usable core, and no more than the open-file limit
    (``RLIMIT_NOFILE``) less :data:`RESERVED_FDS` allows at :data:`FDS_PER_WORKER` each.
    """
    cap = WORKERS_PER_CORE * default_workers()
    try:
        import resource
    except ImportError:  # pragma: no cover - not on POSIX
        return cap
    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY:
        cap = min(cap, (soft - RESERVED_FDS) // FDS_PER_WORKER)
    return max(cap, 1)


def resolved_workers(workers: int | None) -> int:
    """``workers``, or for None every usable core (within :func:`max_workers`)."""
    return min(default_workers(), max_workers()) if workers is None else workers


class ParallelObjective:
    """``objective(X)`` evaluated in ``workers`` processes; use as a context manager.

    Parameters
    ----------
    objective : callable
        Picklable ``f(X) -> (n,)``, e.g. a :class:`planner.problem.problem.PlanningProblem`.
    workers : int
        Number of processes evaluating F, the calling one included (it starts ``workers - 1``);
        1 evaluates in the calling process alone.
    """

    def __init__(self, objective, workers: int):
        if int(workers) != workers or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers}")
        if workers > max_workers():
            raise ValueError(f"workers must be at most {max_workers()} here ({WORKERS_PER_CORE} "
                             f"per core, within the open-file limit), got {workers}")
        self.objective = objective
        self.workers = int(workers)
        self._procs = []
        self._conns = []
        self._pending = []  # replies each worker still owes (a call interrupted mid-way)

    def __enter__(self):
        if self.workers > 1:
            ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
            # Started with SIGINT and SIGTERM held back, so that a signal arriving while a worker
            # starts cannot reach it before its own handlers are set (nor be lost: this
            # process's handler gets it once they are all started and recorded).
            forked = ctx.get_start_method() == "fork"
            with signals_held():
                try:
                    for _ in range(self.workers - 1):
                        here, there = ctx.Pipe(duplex=True)
                        # a forked child holds copies of every main-process end made so far
                        inherited = (*self._conns, here) if forked else ()
                        proc = ctx.Process(target=_worker, daemon=True,
                                           args=(there, self.objective, os.getpid(), inherited))
                        proc.start()
                        there.close()
                        self._procs.append(proc)
                        self._conns.append(here)
                        self._pending.append(0)
                except BaseException:
                    self.close(terminate=True)
                    raise
                # Workers ignore SIGTERM, so multiprocessing's exit handler (terminate, then
                # join) would wait forever for workers of a pool never closed: kill them first.
                # (Registered before a held signal can interrupt this method.)
                weakref.finalize(self, kill_processes, list(self._procs))
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(terminate=exc_type is not None)
        return False

    def close(self, terminate: bool = False) -> None:
        """Stop the workers (``terminate`` kills running work at once)."""
        for conn, proc in zip(self._conns, self._procs):
            if not terminate:
                try:
                    conn.send(None)
                except OSError:
                    pass
        for conn, proc in zip(self._conns, self._procs):
            if not terminate:
                proc.join(timeout=5.0)
            if proc.is_alive():
                proc.kill()  # workers ignore SIGTERM
                proc.join()
            conn.close()
        self._procs, self._conns, self._pending = [], [], []

    def __call__(self, x) -> np.ndarray:
        """Evaluate the rows of ``x`` (n, D)."""
        return self._evaluate(x)

    def method(self, name: str):
        """``f(X)`` evaluating ``objective.<name>(X)`` in the same workers, split the same way.

        E.g. the accurate :meth:`~planner.problem.problem.PlanningProblem.fitness` of a problem
        whose ``__call__`` is its cheaper ranking objective.
        """
        getattr(self.objective, name)  # an AttributeError here, not in a worker
        return functools.partial(self._evaluate, method=name)

    def _evaluate(self, x, method: str | None = None) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        parts = min(self.workers, x.shape[0] // MIN_CHUNK_ROWS)
        if not self._procs or parts < 2:
            return (self.objective if method is None else getattr(self.objective, method))(x)
        self._drain()
        own, *chunks = np.array_split(x, parts)
        for i, chunk in enumerate(chunks):
            self._conns[i].send(chunk if method is None else (method, chunk))
            self._pending[i] += 1
        results = [(self.objective if method is None else getattr(self.objective, method))(own)]
        results += [self._receive(i) for i in range(len(chunks))]
        return np.concatenate(results)

    def _receive(self, i: int) -> np.ndarray:
        try:
            ok, value = self._conns[i].recv()
        except EOFError:
            raise RuntimeError(f"worker process {self._procs[i].pid} died "
                               f"(exit code {self._procs[i].exitcode})") from None
        self._pending[i] -= 1
        if not ok:
            raise value
        return value

    def _drain(self) -> None:
        """Discard replies left over from a call that was interrupted before it collected them."""
        for i, owed in enumerate(self._pending):
            for _ in range(owed):
                try:
                    self._receive(i)
                except Exception:  # noqa: BLE001 - stale reply of an abandoned call
                    pass
