"""What a run tells as it goes: one observer object with a method per kind of event.

The planner reports progress through an :class:`Observer` and never prints: the command line's
tqdm bars (:class:`planner.cli.progress.Progress`) are one, a notebook's or a benchmark's timer
another. Subclass :class:`Observer` and override what you need; every method does nothing here.

The stages of a run, in order: ``"kernels"`` (:data:`COMPILE_STAGE`: only in a run that
compiles the numba kernels, the first after an install; :mod:`planner.solve.kernels`),
``"search"`` (counted in generations), ``"polish"`` (reported
through :meth:`Observer.on_polish` only), ``"refine"`` and ``"attitude"`` (exact reach), then
``"correction"`` (the paper's end-effector correction) or ``"result"``: the plan exists and its
result document is being built (:data:`DOCUMENT_STAGES`).
"""

from __future__ import annotations

#: The stage of a run that compiles the numba kernels before the search (the first run after an
#: install; a run that loads them from numba's cache has none).
COMPILE_STAGE = "kernels"
#: The stages that start once the plan exists: what follows only builds its document.
DOCUMENT_STAGES = ("correction", "result")


class Observer:
    """The events of one run; the base class ignores them all."""

    def on_stage(self, name: str, total: int | None = None) -> None:
        """Stage ``name`` starts; ``total``: its generations, if it counts them (the search)."""

    def on_generation(self, info) -> bool:
        """A :class:`planner.optimizers.GenerationInfo` per generation; True stops the search."""
        return False

    def on_polish(self, evaluations: int, budget: int) -> None:
        """The polish has spent ``evaluations`` of its ``budget`` (0 when it starts)."""

    def on_end(self) -> None:
        """The run ended (its document built, or an error or a signal stopped it)."""


class Callbacks(Observer):
    """An observer made of plain callables (each optional), as :func:`planner.solve_problem` takes.

    Parameters
    ----------
    generation : callable, optional
        ``generation(info)``; a true return value stops the search.
    polish : callable, optional
        ``polish(evaluations, budget)``.
    stage : callable, optional
        ``stage(name)`` as each stage but the search starts (``"kernels"`` before it, on a first
        run; ``"refine"``, ``"attitude"``, ``"correction"``, ``"result"`` after it).
    """

    def __init__(self, generation=None, polish=None, stage=None):
        self.generation, self.polish, self.stage = generation, polish, stage

    def on_stage(self, name: str, total: int | None = None) -> None:
        """``stage(name)``, for every stage but the search."""
        if self.stage is not None and name != "search":
            self.stage(name)

    def on_generation(self, info) -> bool:
        """``generation(info)``, true if it asks to stop."""
        return bool(self.generation(info)) if self.generation is not None else False

    def on_polish(self, evaluations: int, budget: int) -> None:
        """``polish(evaluations, budget)``."""
        if self.polish is not None:
            self.polish(evaluations, budget)
