"""Optimizers from other packages (entry point group ``ffplanner.optimizers``) and CMA-ES."""

from __future__ import annotations

import importlib.metadata
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_bad_input

from planner.cli.solve import main
from planner.config.assemble import run_options
from planner.config.files import load_settings
from planner.config.run import check_optimizer
from planner.optimizers import (
    ENTRY_POINT_GROUP,
    OPTIMIZERS,
    OptimizerSpec,
    PluginError,
    minimize,
)

ROOT = Path(__file__).resolve().parent.parent

#: A third party's optimizer module: random search, one OptimizerSpec named ``tiny``.
TINY = textwrap.dedent('''
    """A tiny optimizer plug-in: uniform random search."""
    from dataclasses import dataclass

    import numpy as np

    from planner.optimizers import OptimizerSpec
    from planner.optimizers.checks import evaluate
    from planner.optimizers.result import Snapshot


    @dataclass(frozen=True)
    class TinyParams:
        generations: int = 3
        population: int = 8
        polish_evaluations: int = 0
        convergence_patience: int | None = None
        convergence_ftol: float = 0.0
        convergence_xtol: float = 0.0


    class TinySearch:
        swarm_names = ("tiny",)

        def __init__(self, objective, lower, upper, rng, params, x0=None):
            self.objective, self.lower, self.upper, self.rng = objective, lower, upper, rng
            self.p, self.evaluations, self.best = params, 0, (None, np.inf)

        def initialise(self):
            return self.step()

        def step(self):
            x = self.rng.uniform(self.lower, self.upper, (self.p.population, self.lower.size))
            f = evaluate(self.objective, x)
            self.evaluations += len(x)
            k = int(np.argmin(f))
            if self.best[0] is None or f[k] < self.best[1]:
                self.best = (x[k].copy(), float(f[k]))
            return Snapshot(x=self.best[0], fun=self.best[1],
                            swarm_best_f=np.array([self.best[1]]), spread=1.0,
                            evaluations=self.evaluations)


    SPEC = OptimizerSpec(name="tiny", params=TinyParams, search=TinySearch,
                         summary="uniform random search (a plug-in)")
    ''')


@pytest.fixture
def plugins(monkeypatch, tmp_path):
    """Install fake entry points: ``plugins({"tiny": "module:attr"}, {"module": source})``."""
    saved = dict(dict.items(OPTIMIZERS))
    monkeypatch.syspath_prepend(str(tmp_path))

    def install(entries: dict, modules: dict):
        for name, source in modules.items():
            (tmp_path / f"{name}.py").write_text(source)
        points = [importlib.metadata.EntryPoint(name=k, value=v, group=ENTRY_POINT_GROUP)
                  for k, v in entries.items()]

        def entry_points(**select):
            assert select == {"group": ENTRY_POINT_GROUP}
            return points
        monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
        OPTIMIZERS.reset()
    yield install
    dict.clear(OPTIMIZERS)
    dict.update(OPTIMIZERS, saved)
    OPTIMIZERS.reset()
    for name in ("tiny_plugin", "tiny_broken", "tiny_silent"):
        sys.modules.pop(name, None)


def test_a_plugin_is_loaded_at_the_first_lookup_and_runs(plugins):
    plugins({"tiny": "tiny_plugin:SPEC"}, {"tiny_plugin": TINY})
    assert "tiny_plugin" not in sys.modules  # nothing imported before a lookup
    assert list(OPTIMIZERS)[-1] == "tiny" and "mspso" in OPTIMIZERS
    assert isinstance(OPTIMIZERS["tiny"], OptimizerSpec) and check_optimizer("tiny") == "tiny"
    result = minimize("tiny", lambda X: np.sum(X ** 2, axis=1), -np.ones(3), np.ones(3),
                      np.random.default_rng(0))
    assert result.generations == 3 and result.evaluations == 32 and np.isfinite(result.fun)


def test_a_module_that_registers_itself_is_a_plugin(plugins):
    source = TINY + "\nfrom planner.optimizers import register_optimizer\n" \
        "register_optimizer('tiny', TinyParams, TinySearch)\n"
    plugins({"tiny": "tiny_plugin"}, {"tiny_plugin": source})
    assert OPTIMIZERS["tiny"].params.__name__ == "TinyParams"


@pytest.mark.parametrize("case", ["import-error", "registers-nothing", "wrong-name"])
def test_a_broken_plugin_is_an_error_naming_it(plugins, case):
    entry, modules, words = {
        "import-error": ("tiny_broken:SPEC", {"tiny_broken": "import no_such_module\n"},
                         ["cannot be loaded", "no_such_module"]),
        "registers-nothing": ("tiny_silent", {"tiny_silent": "X = 1\n"},
                              ["registered no optimizer"]),
        "wrong-name": ("tiny_plugin:SPEC", {"tiny_plugin": TINY.replace(
            'name="tiny"', 'name="other"')}, ["names the optimizer 'other'"]),
    }[case]
    plugins({"tiny": entry}, modules)
    assert "mspso" in OPTIMIZERS and "tiny" not in OPTIMIZERS  # the others still work
    for lookup in (lambda: OPTIMIZERS["tiny"], lambda: check_optimizer("tiny")):
        with pytest.raises(PluginError) as error:
            lookup()
        message = str(error.value)
        assert "'tiny'" in message and entry in message and ENTRY_POINT_GROUP in message
        assert all(word in message for word in words)


def test_a_broken_plugin_on_the_command_line_is_one_error_line(plugins, tmp_path, capfd):
    plugins({"tiny": "tiny_broken:SPEC"}, {"tiny_broken": "raise RuntimeError('boom')\n"})
    assert_bad_input(capfd, ["--optimizer", "tiny"], tmp_path / "out", "tiny", "boom")


def test_cma_is_registered_and_configurable(tmp_path):
    assert "cma" in OPTIMIZERS and check_optimizer("cma", "--optimizer") == "cma"
    config = tmp_path / "c.toml"
    config.write_text('[optimizer]\nname = "cma"\n')
    assert run_options(load_settings(config)).optimizer == "cma"


@pytest.mark.slow
def test_optimizer_cma_plans_the_paper_case(tmp_path):
    out = tmp_path / "out"
    assert main(["--optimizer", "cma", "--generations", "2", "--workers", "1",
                 "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["optimizer"] == "cma" and doc["reached"] is True
    assert doc["generations"] == 2 and np.isfinite(doc["fitness"])


@pytest.mark.slow
def test_a_pip_installed_plugin_runs_from_the_command_line(tmp_path):
    source = tmp_path / "src"
    (source / "tiny_opt").mkdir(parents=True)
    (source / "tiny_opt" / "__init__.py").write_text(TINY)
    (source / "pyproject.toml").write_text(textwrap.dedent(f'''
        [build-system]
        requires = ["setuptools"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "tiny-opt"
        version = "0.1"

        [project.entry-points."{ENTRY_POINT_GROUP}"]
        tiny = "tiny_opt:SPEC"
        '''))
    target = tmp_path / "site"
    install = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                              "--target", str(target), str(source)], cwd=tmp_path,
                             capture_output=True, text=True, timeout=600)
    if install.returncode != 0:  # as tests/test_packaging.py: the build backend is fetched
        if os.environ.get("CI"):
            pytest.fail(f"pip install failed: {install.stderr[-2000:]}")
        pytest.skip("cannot build the plug-in here (no build backend reachable)")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), str(ROOT)])}
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "planner.solve", "--optimizer", "tiny",
                          "--generations", "1", "--workers", "1", "--out", str(out), "--quiet"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode in (0, 3), run.stderr
    doc = json.loads((out / "result.json").read_text())
    assert doc["optimizer"] == "tiny" and doc["generations"] == 1
    help_text = subprocess.run([sys.executable, "-m", "planner.solve", "--help"], cwd=tmp_path,
                               env=env, capture_output=True, text=True).stdout
    assert "tiny" in help_text
