"""Tests of planner.solve.kernels (the first run's compile stage) and of bench.firstplan."""

import io
import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from planner.cli.progress import COMPILE_LABEL, Progress
from planner.solve.kernels import compile_stage
from planner.solve.observer import COMPILE_STAGE, Observer

ROOT = Path(__file__).resolve().parents[1]


class Stages(Observer):
    def __init__(self):
        self.names = []

    def on_stage(self, name, total=None):
        self.names.append(name)


def kernel(module: str):
    """A new uncompiled numba function that says it belongs to ``module``."""
    def add(a, b):
        return a + b
    add.__module__ = module
    return numba.njit(add)


def test_a_planner_kernel_compiling_starts_the_stage_once():
    first, second = kernel("planner.fake_kernel"), kernel("planner.fake_kernel")
    stages = Stages()
    with compile_stage(stages) as listener:
        assert first(1.0, 2.0) == 3.0
        assert second(1, 2) == 3  # a second compile in the same stage: no second line
    assert stages.names == [COMPILE_STAGE]
    assert listener.compiled


def test_no_stage_when_nothing_compiles_or_not_a_planner_kernel():
    compiled, foreign = kernel("planner.fake_kernel"), kernel("elsewhere.module")
    compiled(1.0, 2.0)  # compiled before the stage: loading is not compiling
    stages = Stages()
    with compile_stage(stages) as listener:
        compiled(3.0, 4.0)
        foreign(1.0, 2.0)
    assert stages.names == []
    assert not listener.compiled


def test_the_compile_stage_line_has_its_time_and_no_rate():
    stream = io.StringIO()
    progress = Progress(stream=stream, interval=0.0)
    progress.on_stage(COMPILE_STAGE)
    progress.on_stage("search", 3)
    progress.on_end()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith(COMPILE_LABEL + ": 00:0")
    assert "gen/s" not in lines[0] and "<" not in lines[0]
    assert lines[-1].startswith("search")


@pytest.mark.slow
def test_first_plan_on_an_empty_cache_is_told_and_not_far_above_a_warm_one(tmp_path):
    # --quick: one cold/warm pair of 2-generation default plans, each a subprocess with
    # NUMBA_CACHE_DIR a new folder (without it numba would reuse the kernels beside the modules)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run([sys.executable, "-m", "bench.firstplan", "--quick"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=900, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    row = next(line for line in run.stdout.splitlines() if line.startswith("| 1 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[5] == "yes" and cells[6] == "no"  # the compile line on the cold run alone
    ratio = float(run.stdout.split("ratio ")[-1])
    # the quick plan is a fraction of the default one while the compile is the same: its bound
    # is looser than the full run's 2 (docs/benchmarks.md, "The first plan")
    assert ratio <= 3.0, run.stdout


def test_background_compile_uses_the_plans_own_signatures():
    # the background process is useful only if its tiny inputs have the types a plan passes:
    # after a plan's evaluation and compile_kernels, each kernel has one specialization
    import planner
    from planner.solve.kernels import BACKGROUND_KERNELS, compile_kernels

    problem = planner.load_problem(reach="exact")
    problem.objective(0.5 * (problem.box_lower + problem.box_upper)[None])
    compile_kernels()
    for kernel in BACKGROUND_KERNELS:
        assert len(kernel.signatures) == 1, (kernel.py_func.__name__, kernel.signatures)


def test_uncached_sees_an_empty_cache(tmp_path, monkeypatch):
    from planner.solve.kernels import BACKGROUND_KERNELS, uncached

    assert uncached([]) == []
    kernel = BACKGROUND_KERNELS[1]
    monkeypatch.setattr(kernel._cache._cache_file, "_index_path", str(tmp_path / "none.nbi"))
    assert kernel in uncached()
