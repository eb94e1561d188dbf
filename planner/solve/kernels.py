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

Compiling is one core's work, and the kernels are independent: :func:`precompile_in_background`
(the command line calls it before it loads the problem) forks a process that compiles the
kinematics, rollout and quaternion kernels on tiny inputs of the plan's argument types while
this process loads the problem, whose clearance model compiles the collision kernel meanwhile.
numba looks in its cache at the moment it would compile, so this process then loads what the
child wrote, and a kernel it reaches before the child is done waits for the child (compiling it
a second time would take a core from the child).
The child is started only when one of those kernels has nothing in the cache: a warm run forks
nothing.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os

import numpy as np
from numba.core import event

from planner.core import lie
from planner.dynamics import rollout_kernel
from planner.model import kinematics_kernel
from planner.model.chain import Chain
from planner.solve.observer import COMPILE_STAGE, Observer
from planner.solve.parallel import die_with_parent, release_in_child, signals_held

#: The kernels the background process compiles, in the order a plan first needs them (the
#: collision kernel, needed first, is this process's own).
BACKGROUND_KERNELS = (kinematics_kernel._kinematics, rollout_kernel._integrate, lie._shepperd)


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


def uncached(kernels=BACKGROUND_KERNELS) -> list:
    """The ``kernels`` with no machine code in numba's cache (none when it cannot tell)."""
    try:
        return [k for k in kernels if not k._cache._cache_file._load_index()]
    except (AttributeError, OSError):  # not a caching dispatcher (NUMBA_DISABLE_JIT), no folder
        return []


def _tiny_chain() -> Chain:
    """A one-joint arm on the free flyer, in the dtypes of ``chain_arrays``."""
    joints = 3
    return Chain(parents=np.array([0, 0, 1], dtype=np.int64),
                 q_index=np.zeros(joints, dtype=np.int64),
                 prismatic=np.zeros(joints, dtype=np.int64),
                 aligned=np.full(joints, 2, dtype=np.int64),
                 axes=np.tile([0.0, 0.0, 1.0], (joints, 1)),
                 fixed_rotation=np.tile(np.eye(3), (joints, 1, 1)),
                 fixed_translation=np.zeros((joints, 3)), masses=np.ones(joints),
                 levers=np.zeros((joints, 3)), carries=np.ones((joints, joints), dtype=np.bool_),
                 ee_joint=2, ee_translation=np.zeros(3), total_mass=float(joints))


def compile_kernels() -> None:
    """Compile (or load) :data:`BACKGROUND_KERNELS` by calling their entries on tiny inputs."""
    kinematics_kernel.kinematics(_tiny_chain(), np.zeros((1, 1)))
    rollout_kernel.integrate(np.zeros((1, 6, 1, 7)), np.zeros((1, 1)), 1, 1.0, 0, 4, 0.1,
                             np.zeros((3, 4)), False)
    lie.rotation_to_quaternion_wxyz(np.eye(3))


def _child(parent: int) -> None:
    release_in_child()
    die_with_parent(parent)
    try:
        compile_kernels()
    finally:
        os._exit(0)  # nothing of this process's exit handlers (the parent's, copied)


def precompile_in_background():
    """Start the process that compiles :data:`BACKGROUND_KERNELS`, if one is uncached.

    Returns the process (a daemon: it ends with this one), or None (all cached, or no fork).
    """
    if os.name != "posix" or not uncached():
        return None
    ctx = multiprocessing.get_context("fork")
    with signals_held():
        proc = ctx.Process(target=_child, args=(os.getpid(),), daemon=True)
        try:
            proc.start()
        except (OSError, AssertionError):  # no process (limits, a daemonic caller)
            return None
    try:
        for kernel in BACKGROUND_KERNELS:
            _wait_before_loading(kernel._cache, proc)
    except AttributeError:  # another numba's cache: this process compiles what it needs too
        pass
    return proc


def _wait_before_loading(cache, proc) -> None:
    """Make ``cache``'s next look-up wait for ``proc``: load what it compiled, not compile it.

    numba looks in a kernel's cache just before it would compile it; a look-up while the child
    is still compiling that kernel would miss and compile it a second time, here, on a core the
    child needs. Waiting instead costs at most the child's remaining compile.
    """
    load = cache.load_overload

    def load_overload(*args, **kwargs):
        proc.join()
        cache.__dict__.pop("load_overload", None)  # once: numba's own method again
        return load(*args, **kwargs)

    cache.load_overload = load_overload


__all__ = ["BACKGROUND_KERNELS", "compile_kernels", "compile_stage", "precompile_in_background",
           "uncached"]
