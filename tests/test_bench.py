"""Every benchmark entry point runs in its ``--quick`` mode, so a benchmark never rots.

The entry points are discovered (every ``bench/*.py`` with a ``main``), so a new benchmark is
covered without editing this file. The figures are not checked here (they are measurements, on
whatever machine runs the tests); that each script runs to the end and prints them is.
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # every benchmark's --quick run in a subprocess

ROOT = Path(__file__).resolve().parent.parent


def entry_points():
    for path in sorted((ROOT / "bench").glob("*.py")):
        tree = ast.parse(path.read_text())
        if any(isinstance(node, ast.FunctionDef) and node.name == "main" for node in tree.body):
            yield path.stem


def test_every_bench_module_with_a_main_is_found():
    found = set(entry_points())
    assert {"rollout", "plan", "compare", "collision", "sweep"} <= found


@pytest.mark.parametrize("name", list(entry_points()))
def test_bench_runs_quick(name, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run([sys.executable, "-m", f"bench.{name}", "--quick"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=900, env=env)
    assert run.returncode == 0, f"bench.{name} --quick failed:\n{run.stderr[-3000:]}"
    assert run.stdout.strip(), f"bench.{name} --quick printed nothing"


def test_plan_times_a_baseline_checkout_in_the_same_rounds(tmp_path):
    # this very checkout as the baseline: its paper-settings plan runs in a subprocess from
    # there (the old-API fallbacks aside, the path an older worktree takes) and is reported
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run([sys.executable, "-m", "bench.plan", "--reach", "--quick",
                          "--baseline", str(ROOT)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=900, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    assert f"The paper-settings plan of {ROOT}" in run.stdout


def test_plan_refuses_a_baseline_that_is_no_checkout(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run([sys.executable, "-m", "bench.plan", "--reach", "--quick",
                          "--baseline", str(tmp_path)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300, env=env)
    assert run.returncode == 2 and "no planner/ folder there" in run.stderr
