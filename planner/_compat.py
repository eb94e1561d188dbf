"""The module names of the flat layout (before the subpackages), kept importing.

``import planner.objective`` gives the module :mod:`planner.problem.objective` itself (one
module object under two names, so a registry or a monkeypatch reaches both). Names that are now
subpackages (``planner.solve``, ``planner.sweep``, ``planner.config``, ``planner.problem``,
``planner.collision``, ``planner.export``) are packages whose attributes include the old
module's names.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys

#: ``planner.<old>`` -> ``planner.<new>``.
MOVED = {
    "exceptions": "core.errors", "io": "core.io", "data": "core.data", "lie": "core.lie",
    "ranges": "core.ranges", "gradients": "problem.gradients", "compiled": "core.compiled",
    "robot": "model.robot", "validation": "model.validation", "arms": "model.arms",
    "mount": "model.mount", "kinematics_kernel": "model.kinematics_kernel", "ik": "model.ik",
    "momentum": "model.momentum", "coupling": "model.coupling",
    "trajectory": "paths.family", "families": "paths", "families.paper": "paths.paper",
    "families.paper_kernel": "paths.paper_kernel", "families.bspline": "paths.bspline",
    "families.bernstein": "paths.bernstein", "families.peak_kernel": "paths.peak_kernel",
    "rollout": "dynamics.rollout", "rollout_kernel": "dynamics.rollout_kernel",
    "grouped": "dynamics.grouped", "reach": "dynamics.reach", "reference": "dynamics.reference",
    "proxy": "collision.proxy", "proxy_kernel": "collision.proxy_kernel",
    "distances": "collision.distances", "distance_kernels": "collision.distance_kernels",
    "clearance": "collision.clearance", "task": "problem.task", "limits": "problem.limits",
    "objective": "problem.objective", "assemble": "config.assemble",
    "config_values": "config.values", "settings": "config.settings", "plan": "solve.plan",
    "refine": "solve.refine", "attitude": "solve.attitude", "correction": "solve.correction",
    "parallel": "solve.parallel", "background": "solve.background", "mintime": "solve.mintime",
    "outcome": "results.outcome", "report": "results.document", "schema": "results.schema",
    "summary": "results.summary", "interrupts": "cli.interrupts", "progress": "cli.progress",
    "hooks": "cli.hooks", "grid": "sweep.grid", "sweep_rows": "sweep.rows",
}


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``planner.<old>`` and loads it as the module it moved to."""

    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith("planner.") or fullname[8:] not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        return importlib.import_module("planner." + MOVED[spec.name[8:]])

    def exec_module(self, module):
        pass


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(finder, _Alias) for finder in sys.meta_path):
        sys.meta_path.insert(0, _Alias())  # before the path finder: one module, not a copy


def forward(package: str, old_module: str):
    """A module ``__getattr__`` for a subpackage that was a module: the old module's names.

    ``planner.problem`` was the module now at :mod:`planner.problem.problem`; with
    ``__getattr__ = forward("planner.problem", "planner.problem.problem")`` in the package,
    ``from planner.problem import PlanningProblem`` still works. Submodule names are left to the
    import system, so ``from planner.problem import task`` imports the submodule.
    """
    import importlib.util

    def __getattr__(name):
        if name.startswith("__") or importlib.util.find_spec(f"{package}.{name}") is not None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(old_module), name)

    return __getattr__
