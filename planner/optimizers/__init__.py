"""Box-constrained swarm optimizers that see arrays only.

Every optimizer runs through one entry point, :func:`minimize`
(``minimize(name, objective, lower, upper, rng, params=None, callback=None, x0=None)``), with
``objective(X) -> f`` for ``X`` of shape ``(n, D)``; it returns an :class:`OptimizeResult`.
:data:`OPTIMIZERS` maps the names used on the command line to an :class:`OptimizerSpec`
(parameter class and state machine); :func:`register_optimizer` adds one. The
``minimize_<name>`` functions are :func:`minimize` with the name filled in;
:func:`with_generations` changes the generation budget of any parameter set.

May import :mod:`planner.core` only, and no robot library: they know nothing about robots.
"""

from planner.optimizers.checks import with_generations
from planner.optimizers.mspso import MultiSwarmPSOParams, minimize_mspso  # noqa: I001 (registers)
from planner.optimizers.pso import GlobalBestPSOParams, minimize_pso
from planner.optimizers.registry import (
    OPTIMIZERS,
    OptimizerSpec,
    minimize,
    optimizer_spec,
    register_optimizer,
)
from planner.optimizers.result import GenerationInfo, OptimizeResult, Params, Search
from planner.optimizers.sapso import SimulatedAnnealingPSOParams, minimize_sapso

__all__ = [
    "OPTIMIZERS",
    "GenerationInfo",
    "GlobalBestPSOParams",
    "MultiSwarmPSOParams",
    "OptimizeResult",
    "OptimizerSpec",
    "Params",
    "Search",
    "SimulatedAnnealingPSOParams",
    "minimize",
    "minimize_mspso",
    "minimize_pso",
    "minimize_sapso",
    "optimizer_spec",
    "register_optimizer",
    "with_generations",
]
