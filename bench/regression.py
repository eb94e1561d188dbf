"""Same seeds, same plans as another checkout: ``python -m bench.regression --baseline CHECKOUT``.

For each case (the default plan, the paper's method ``--config configs/paper.toml``, ``--config
configs/paper_bspline.toml``, ``--robot ur5``, ``--robot panda``) ``python -m planner.solve --out
DIR --seed SEED`` runs in another checkout of the project (``--baseline``, the old side: cwd and
``PYTHONPATH`` that checkout, e.g. ``git worktree add ../baseline c9351b9``) and in this one (the
new side), one subprocess each with this interpreter, 1 worker on both sides (a plan is the same
whatever the workers, but 1 keeps the two sides off each other's core). The two ``result.json``
documents must be equal key by key, floats exactly (``==``), apart from the top-level fields of
:data:`IGNORED_KEYS` (the search's wall time and worker count, which change from run to run); so
must the exit codes (3, a flagged plan, is fine if both sides say so) and the files of the two
output folders (figures aside). Absolute paths in the documents (the URDF, the config files) name
each side's own checkout and output folder: they are compared as ``<checkout>/...`` and
``<out>/...``.

One line per case, ``same`` or how many differences, then each difference as its JSON path and
the two values, old first (``terms.clearance: 0.1 != 0.2``). Exit code 0 when every case is the
same, 1 otherwise. ``--quick``: the default case alone, 2 generations (on both sides). Without
``--baseline`` this checkout is compared with itself (the plans are reproducible). This script
does not import ``planner``: each side runs its own.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

#: This checkout (the new side by default).
ROOT = Path(__file__).resolve().parent.parent

#: Top-level ``result.json`` fields that differ from run to run of the same seed.
IGNORED_KEYS = ("wall_time_s", "workers")

#: Entries of an output folder that are not compared (``--plots``).
IGNORED_FILES = ("figures",)

#: The cases: name, then the ``planner.solve`` flags (paths relative to each checkout).
CASES = {
    "default": [],
    "paper": ["--config", "configs/paper.toml"],
    "paper_bspline": ["--config", "configs/paper_bspline.toml"],
    "ur5": ["--robot", "ur5"],
    "panda": ["--robot", "panda"],
}

#: Generation budget of ``--quick``.
QUICK_GENERATIONS = 2

#: The exit codes of a solve that wrote a plan (0, or 3: flagged).
PLAN_EXITS = (0, 3)

#: Largest number of differences printed per case (``--max-diffs``).
MAX_DIFFS = 20

#: Run in each checkout: where its ``planner`` comes from.
PROBE_SCRIPT = "import planner; print(planner.__file__)"


class Side:
    """One checkout: where it is, its environment, the flags its ``planner.solve`` takes."""

    def __init__(self, name: str, checkout: Path):
        self.name = name
        self.checkout = checkout.resolve()
        self.env = dict(os.environ, PYTHONPATH=str(self.checkout))
        self.flags: set[str] = set()

    def probe(self) -> None:
        """Check that ``planner`` imports from this checkout; read the flags of its solve."""
        done = self._python("-c", PROBE_SCRIPT)
        if done.returncode != 0:
            raise SystemExit(f"error: the {self.name} side ({self.checkout}) does not import: "
                             f"{_tail(done.stderr)}")
        where = Path(done.stdout.strip().splitlines()[-1]).resolve()
        if self.checkout not in where.parents:
            raise SystemExit(f"error: the {self.name} side's planner is {where}, not in "
                             f"{self.checkout}")
        done = self._python("-m", "planner.solve", "--help")
        if done.returncode != 0:
            raise SystemExit(f"error: python -m planner.solve --help failed on the {self.name} "
                             f"side ({self.checkout}): {_tail(done.stderr)}")
        self.flags = set(re.findall(r"(--[a-z][a-z-]*)", done.stdout))

    def _python(self, *args) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, *args], cwd=self.checkout, env=self.env,
                              capture_output=True, text=True, check=False)

    def solve(self, out: Path, flags: list[str], timeout: float) -> "Run":
        """``python -m planner.solve --out OUT FLAGS`` in this checkout, to the end."""
        started = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, "-m", "planner.solve", "--out", str(out),
                                   *flags], cwd=self.checkout, env=self.env,
                                  capture_output=True, text=True, check=False, timeout=timeout)
            code, stderr = done.returncode, done.stderr
        except subprocess.TimeoutExpired:
            code, stderr = None, f"timed out after {timeout:g} s"
        return Run(self, out, code, stderr, time.perf_counter() - started)

    def replacements(self, out: Path) -> list[tuple[str, str]]:
        """Absolute paths of this side as the placeholders they are compared as."""
        pairs = {str(out.resolve()): "<out>", str(out.absolute()): "<out>",
                 str(self.checkout): "<checkout>"}
        return sorted(pairs.items(), key=lambda kv: -len(kv[0]))  # the longest first


class Run:
    """A finished solve: its exit code, stderr and wall time, its document and output files."""

    def __init__(self, side: Side, out: Path, code, stderr: str, wall: float):
        self.code, self.stderr, self.wall = code, stderr, wall
        self.files = output_files(out)
        self.doc = None
        result = out / "result.json"
        if result.is_file():
            self.doc = normalized(json.loads(result.read_text()), side.replacements(out))


def output_files(out: Path) -> list[str]:
    """Files of an output folder, relative and sorted (:data:`IGNORED_FILES` aside)."""
    if not out.is_dir():
        return []
    return sorted(str(p.relative_to(out)) for p in out.rglob("*")
                  if p.is_file() and p.relative_to(out).parts[0] not in IGNORED_FILES)


def normalized(value, replacements: list[tuple[str, str]]):
    """``value`` with each absolute path of the side in its strings as its placeholder."""
    if isinstance(value, dict):
        return {k: normalized(v, replacements) for k, v in value.items()}
    if isinstance(value, list):
        return [normalized(v, replacements) for v in value]
    if isinstance(value, str):
        for path, placeholder in replacements:
            value = value.replace(path, placeholder)
    return value


def differences(old, new, path: str = ""):
    """Each difference of two JSON values as ``path: old != new`` (floats exactly)."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in list(old) + [k for k in new if k not in old]:
            at = f"{path}.{key}" if path else str(key)
            if key not in new:
                yield f"{at}: {_show(old[key])} != (absent)"
            elif key not in old:
                yield f"{at}: (absent) != {_show(new[key])}"
            else:
                yield from differences(old[key], new[key], at)
    elif isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            yield f"{path}: {len(old)} items != {len(new)} items"
        for i, (a, b) in enumerate(zip(old, new)):
            yield from differences(a, b, f"{path}[{i}]")
    elif not _same(old, new):
        yield f"{path or '(document)'}: {_show(old)} != {_show(new)}"


def _same(a, b) -> bool:
    """Equal scalars of the same JSON type (1 and 1.0 differ); NaN is NaN (the same text)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _show(value, width: int = 80) -> str:
    text = json.dumps(value)  # floats in full (repr)
    return text if len(text) <= width else text[:width - 3] + "..."


def _tail(text: str) -> str:
    return (text.strip().splitlines() or ["no output"])[-1]


def compare(old: Run, new: Run) -> list[str]:
    """The differences of two runs of one case (empty: the same)."""
    found = []
    if old.code != new.code:
        found.append(f"exit code: {old.code} != {new.code}")
    for run, name in ((old, "old"), (new, "new")):
        if run.code not in PLAN_EXITS or run.doc is None:
            found.append(f"the {name} side wrote no plan (exit {run.code}): {_tail(run.stderr)}")
    if old.files != new.files:
        found.append(f"files: {old.files} != {new.files}")
    if old.doc is not None and new.doc is not None:
        docs = [{k: v for k, v in doc.items() if k not in IGNORED_KEYS}
                for doc in (old.doc, new.doc)]
        found += list(differences(*docs))
    return found


def solve_flags(old: Side, new: Side, seed: int, generations: int | None) -> list[str]:
    """The flags of every case's solve, the same on both sides (those both of them take)."""
    common = old.flags & new.flags
    flags = ["--seed", str(seed)]
    if "--workers" in common:
        flags += ["--workers", "1"]
    if generations is not None:
        if "--generations" not in common:
            raise SystemExit("error: --quick needs --generations in both checkouts' "
                             "planner.solve")
        flags += ["--generations", str(generations)]
    if "--quiet" in common:
        flags.append("--quiet")
    return flags


def run_case(old: Side, new: Side, case: str, flags: list[str], root: Path,
             timeout: float) -> tuple[Run, Run]:
    """Both sides of one case, at the same time (1 worker each: one core each)."""
    outs = {side.name: root / side.name / case for side in (old, new)}
    for out in outs.values():
        out.parent.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(2) as pool:
        runs = [pool.submit(side.solve, outs[side.name], flags + CASES[case], timeout)
                for side in (old, new)]
        return runs[0].result(), runs[1].result()


def main(argv=None) -> int:
    """Run every case on both sides; print one line per case; 0 if all are the same."""
    parser = argparse.ArgumentParser(prog="python -m bench.regression", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", type=Path, metavar="CHECKOUT", default=ROOT,
                        help="the old side: another checkout of this project (e.g. a git "
                             "worktree of an older commit); default: this checkout")
    parser.add_argument("--new", type=Path, metavar="CHECKOUT", default=ROOT,
                        help="the new side (default: this checkout, %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="optimizer seed (0)")
    parser.add_argument("--quick", action="store_true",
                        help=f"the default case alone, {QUICK_GENERATIONS} generations")
    parser.add_argument("--keep", type=Path, metavar="DIR",
                        help="write the outputs to DIR/old/CASE and DIR/new/CASE and keep them "
                             "(DIR must be empty or new)")
    parser.add_argument("--max-diffs", type=int, default=MAX_DIFFS, metavar="N",
                        help=f"differences printed per case ({MAX_DIFFS}; 0: all)")
    parser.add_argument("--timeout", type=float, default=900.0, metavar="S",
                        help="seconds a solve may take (900)")
    args = parser.parse_args(argv)
    for flag, checkout in (("--baseline", args.baseline), ("--new", args.new)):
        if not (checkout / "planner").is_dir():
            parser.error(f"{flag} {checkout}: no planner/ folder there")
    if args.seed < 0:
        parser.error("--seed must be >= 0")
    if args.keep is not None and args.keep.exists() and (
            not args.keep.is_dir() or any(args.keep.iterdir())):
        parser.error(f"--keep {args.keep}: not an empty folder")

    old, new = Side("old", args.baseline), Side("new", args.new)
    for side in (old, new):
        side.probe()
    cases = ["default"] if args.quick else list(CASES)
    flags = solve_flags(old, new, args.seed, QUICK_GENERATIONS if args.quick else None)
    print(f"old: {old.checkout}\nnew: {new.checkout}\n"
          f"python -m planner.solve --out DIR/{{old,new}}/CASE {' '.join(flags)} [case flags]; "
          f"ignored: {', '.join(IGNORED_KEYS)}")

    with tempfile.TemporaryDirectory(prefix="bench-regression-") as scratch:
        root = Path(scratch) if args.keep is None else args.keep.resolve()
        all_same = True
        for case in cases:
            old_run, new_run = run_case(old, new, case, flags, root, args.timeout)
            found = compare(old_run, new_run)
            all_same = all_same and not found
            codes = (old_run.code if old_run.code == new_run.code
                     else f"{old_run.code} != {new_run.code}")
            walls = f"(old {old_run.wall:.1f} s, new {new_run.wall:.1f} s, exit {codes})"
            if not found:
                print(f"{case}: same {walls}", flush=True)
                continue
            print(f"{case}: {len(found)} difference{'s' if len(found) > 1 else ''} {walls}")
            shown = found if args.max_diffs <= 0 else found[:args.max_diffs]
            for line in shown:
                print(f"  {line}")
            if len(shown) < len(found):
                print(f"  ... and {len(found) - len(shown)} more (--max-diffs 0: all)")
            sys.stdout.flush()
        if args.keep is not None:
            print(f"outputs kept in {root}")
    return 0 if all_same else 1


if __name__ == "__main__":
    raise SystemExit(main())
