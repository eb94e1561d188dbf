"""Box-constrained swarm optimizers that see arrays only.

Every optimizer runs through one entry point, :func:`minimize`
(``minimize(name, objective, lower, upper, rng, params=None, callback=None, x0=None)``), with
``objective(X) -> f`` for ``X`` of shape ``(n, D)``; it returns an :class:`OptimizeResult`.
:data:`OPTIMIZERS` maps the names used on the command line to an :class:`OptimizerSpec`
(parameter class and state machine); :func:`register_optimizer` adds one, and another package
adds one as an entry point of the group ``ffplanner.optimizers`` (loaded at the first lookup,
:mod:`.registry`). The swarms are :mod:`.mspso`, :mod:`.sapso` and :mod:`.pso`; CMA-ES through
pycma is :mod:`.cmaes` (``cma``). The
``minimize_<name>`` functions are :func:`minimize` with the name filled in;
:func:`with_generations` changes the generation budget of any parameter set.

May import :mod:`planner.core` only, and no robot library: they know nothing about robots.
"""

# The import order is the registration order (--help lists mspso, pso, sapso, cma).
from planner.optimizers.checks import with_generations  # noqa: I001
from planner.optimizers.mspso import MultiSwarmPSOParams, minimize_mspso
from planner.optimizers.pso import GlobalBestPSOParams, minimize_pso
from planner.optimizers.registry import (
    ENTRY_POINT_GROUP,
    OPTIMIZERS,
    OptimizerSpec,
    PluginError,
    minimize,
    optimizer_spec,
    register_optimizer,
)
from planner.optimizers.result import GenerationInfo, OptimizeResult, Params, Search
from planner.optimizers.sapso import SimulatedAnnealingPSOParams, minimize_sapso
from planner.optimizers.cmaes import CMAESParams  # registered after the swarms

__all__ = [
    "CMAESParams",
    "ENTRY_POINT_GROUP",
    "OPTIMIZERS",
    "GenerationInfo",
    "GlobalBestPSOParams",
    "MultiSwarmPSOParams",
    "OptimizeResult",
    "OptimizerSpec",
    "Params",
    "PluginError",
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
