"""The package's shape: the import-linter contract holds, and the flat-layout names still import.

The contract (pyproject.toml, ``[tool.importlinter]``) is the layer order of
docs/architecture.md; ``lint-imports`` runs in .ci/run too. The aliases of planner._compat keep
the module names of the flat layout working for users' scripts.
"""

import importlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import planner
from planner import _compat

ROOT = Path(__file__).resolve().parent.parent


def test_the_import_contracts_hold():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    if not Path(exe).exists():
        pytest.fail("lint-imports not found: install the [test] extra (import-linter)")
    run = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert "BROKEN" not in run.stdout


@pytest.mark.parametrize("old, new", sorted(_compat.MOVED.items()))
def test_a_flat_layout_name_is_the_moved_module(old, new):
    assert importlib.import_module(f"planner.{old}") is importlib.import_module(f"planner.{new}")


@pytest.mark.parametrize("package, name", [
    ("planner.problem", "PlanningProblem"), ("planner.config", "load_settings"),
    ("planner.collision", "CollisionModel"), ("planner.solve", "main"),
    ("planner.sweep", "main"), ("planner.export", "write_exports"),
])
def test_a_subpackage_that_was_a_module_keeps_its_names(package, name):
    assert callable(getattr(importlib.import_module(package), name))


def test_a_subpackage_still_imports_its_submodules_by_name():
    from planner.problem import task  # a submodule, not an attribute of the old module

    assert task.__name__ == "planner.problem.task"


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
        importlib.import_module("planner.problem").nothing_here
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("planner.nothing_here")


def test_every_subpackage_says_what_it_owns_and_may_import():
    for folder in sorted(p for p in (ROOT / "planner").iterdir() if (p / "__init__.py").exists()):
        doc = importlib.import_module(f"planner.{folder.name}").__doc__
        assert doc and ("import" in doc), f"planner/{folder.name}/__init__.py: no docstring"


def test_importing_planner_loads_no_subpackage():
    run = subprocess.run([sys.executable, "-c", "import sys, planner; "
                          "print(sorted(m for m in sys.modules if m.startswith('planner.')))"],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    assert run.stdout.strip() == "['planner._compat']"
    assert planner.__all__
