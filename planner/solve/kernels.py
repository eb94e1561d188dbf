"""The compiled kernels' first run: compiled before the search, told as a stage of its own.

numba compiles a kernel (:mod:`planner.core.compiled`) the first time it is called with an
argument type it has no machine code for, and keeps that code in its cache, so only the first
run after an install (or after the kernels' source changed) compiles; every later run loads.
:func:`planner.solve.plan.optimize` evaluates the objective once before the search (and before
it forks its workers, which so inherit the kernels instead of each compiling them), inside
:func:`compile_stage`: when numba starts compiling a planner kernel, the observer is told of
the stage :data:`planner.solve.observer.COMPILE_STAGE`, so the compile time shows as that
stage's time and never as the first generation's (no ETA from a compiling generation). A run
whose kernels are all cached has no such stage.
"""

from __future__ import annotations

import contextlib

from numba.core import event

from planner.solve.observer import COMPILE_STAGE, Observer


class _FirstCompile(event.Listener):
    """Tell ``observer`` of the compile stage when numba first compiles a planner kernel."""

    def __init__(self, observer: Observer):
        self.observer = observer
        self.compiled = False

    def on_start(self, ev) -> None:
        dispatcher = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if not self.compiled and module.startswith("planner."):
            self.compiled = True
            self.observer.on_stage(COMPILE_STAGE)

    def on_end(self, ev) -> None:
        pass


@contextlib.contextmanager
def compile_stage(observer: Observer):
    """Within: the first compile of a planner kernel starts the observer's compile stage.

    Yields the listener; its ``compiled`` is True once a kernel was compiled.
    """
    listener = _FirstCompile(observer)
    with event.install_listener("numba:compile", listener):
        yield listener


__all__ = ["compile_stage"]
