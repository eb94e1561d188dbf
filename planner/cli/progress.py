"""Progress of a planning run on stderr, one tqdm bar per stage: search, polish or refine, result.

On a terminal each stage is a live tqdm bar. Anywhere else (a log file, a pipe, CI) the same
tqdm line is written as a plain line, at most every ``interval`` seconds and once when the stage
ends, so a long run's log shows where it is without carriage returns. A disabled
:class:`Progress` writes nothing (``--quiet``).

This is the thin outer layer: the planner reports to an observer
(:class:`planner.solve.observer.Observer`: the start of each stage, a
:class:`planner.optimizers.GenerationInfo` per generation, the polish's evaluation count) and
never imports this module; :class:`Progress` is that observer. The stage that builds the result
(with the paper's end-effector correction, if any) shows its time, and so does the first run's
compile of the numba kernels (:data:`COMPILE_LABEL`, before the search's bar: the first
generation's rate and ETA are the search's, not the compiler's).
"""

from __future__ import annotations

import sys

from tqdm import tqdm

from planner.solve.observer import COMPILE_STAGE, Observer

#: What the line of the compile stage says (the stage's time follows).
COMPILE_LABEL = "compiling kernels (first run, once per install)"
#: Seconds between two plain progress lines when stderr is not a terminal.
LINE_INTERVAL = 5.0


class _Lines:
    """A file for tqdm that turns its carriage-return updates into whole lines."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> None:
        line = text.replace("\r", "").replace("\n", "").strip()
        if line:
            self.stream.write(line + "\n")

    def flush(self) -> None:
        self.stream.flush()


class Progress(Observer):
    """The stages of one run, each a tqdm bar: the observer of the command line's runs.

    Parameters
    ----------
    enabled : bool
        False writes nothing.
    stream : file, optional
        Where to write (``sys.stderr`` by default).
    interval : float
        Seconds between plain lines when ``stream`` is not a terminal [s].
    """

    def __init__(self, enabled: bool = True, stream=None, interval: float = LINE_INTERVAL):
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        self.interval = interval
        self.bar = None
        self.name = None

    def _tty(self) -> bool:
        isatty = getattr(self.stream, "isatty", None)
        return bool(isatty and isatty())

    def stage(self, name: str, total: int | None, unit: str, **options) -> None:
        """End the current stage and start the bar of stage ``name`` (``options``: tqdm's)."""
        self.close()
        self.name = name
        if not self.enabled:
            return
        if self._tty():
            self.bar = tqdm(total=total, desc=name, unit=unit, file=self.stream, leave=True,
                            **options)
        else:
            self.bar = tqdm(total=total, desc=name, unit=unit, file=_Lines(self.stream),
                            mininterval=self.interval, miniters=1, ascii=True, ncols=100,
                            **options)

    def _set(self, n: int, postfix: str | None = None) -> None:
        if self.bar is None:
            return
        if postfix is not None:
            self.bar.set_postfix_str(postfix, refresh=False)
        self.bar.update(n - self.bar.n)

    def on_stage(self, name: str, total: int | None = None) -> None:
        """Stage ``name`` starts: a bar of ``total`` generations, or (None) its time alone."""
        if name == COMPILE_STAGE:
            if self.name != COMPILE_LABEL:  # one line, however many steps compile
                self.begin(COMPILE_LABEL)
        elif total is None:
            self.begin(name)
        else:
            self.stage(name, total, "gen")

    def on_generation(self, info) -> bool:
        """One :class:`GenerationInfo` per generation (never asks to stop)."""
        self._set(info.generation, f"best F {info.best_f:.6g}, {info.evaluations} evaluations")
        return False

    def on_polish(self, evaluations: int, budget: int) -> None:
        """The polish: ``evaluations`` of at most ``budget`` spent so far (its own bar)."""
        if self.name != "polish":
            self.stage("polish", budget, "eval")
        self._set(evaluations)

    def begin(self, name: str) -> None:
        """Start stage ``name`` that reports no counts (the refine, the correction): its time."""
        self.stage(name, None, "", bar_format="{desc}: {elapsed}")

    def close(self) -> None:
        """End the current stage (its bar stays as the stage's last line)."""
        if self.bar is not None:
            self.bar.close()
        self.bar = None
        self.name = None

    def on_end(self) -> None:
        """The run ended: close the last bar."""
        self.close()


__all__ = ["COMPILE_LABEL", "LINE_INTERVAL", "Progress"]
