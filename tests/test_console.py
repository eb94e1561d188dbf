"""The ``ffplanner`` console script: its --version and the python -m commands under one name."""

from __future__ import annotations

import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

import ffplanner_cli
import planner

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_version_is_the_projects(capsys):
    assert ffplanner_cli.main(["--version"]) == 0
    assert capsys.readouterr().out == f"ffplanner {PROJECT['version']}\n"
    assert planner.__version__ == PROJECT["version"]


def test_the_console_script_is_this_main():
    module, name = PROJECT["scripts"]["ffplanner"].split(":")
    assert getattr(__import__(module), name) is ffplanner_cli.main


@pytest.mark.parametrize("command", list(ffplanner_cli.COMMANDS))
def test_every_command_is_a_python_m_module(command):
    module = ffplanner_cli.COMMANDS[command][0]
    spec = find_spec(module)
    main = find_spec(f"{module}.__main__") if spec.submodule_search_locations else spec
    assert main is not None, module


@pytest.mark.filterwarnings("ignore:.*found in sys.modules:RuntimeWarning")  # imported here before
@pytest.mark.parametrize("command, option", [("solve", "--coefficients"),
                                             ("replay", "--html"), ("export", "--rate"),
                                             ("sweep", "--grid"), ("figures", "--out")])
def test_command_help_is_the_modules(command, option, capsys):
    assert ffplanner_cli.main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m ") and option in out


def test_bad_input_keeps_the_commands_exit_code(capsys):
    assert ffplanner_cli.main(["solve", "--no-such-option"]) == 2
    assert capsys.readouterr().err.startswith("error: unrecognized arguments: --no-such-option")
    assert ffplanner_cli.main(["plan"]) == 2
    assert "unknown command 'plan'" in capsys.readouterr().err
    assert ffplanner_cli.main([]) == 2
    capsys.readouterr()
    assert ffplanner_cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {name} " in out for name in ffplanner_cli.COMMANDS)


def test_argv_is_restored(capsys):
    before = list(sys.argv)
    ffplanner_cli.main(["export", "--help"])
    assert sys.argv == before


@pytest.mark.slow
def test_the_module_runs_as_a_process(tmp_path):
    env_path = str(ROOT)
    run = subprocess.run([sys.executable, "-m", "ffplanner_cli", "--version"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=60,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": env_path})
    assert run.returncode == 0 and run.stdout.strip() == f"ffplanner {PROJECT['version']}"
    run = subprocess.run([sys.executable, "-m", "ffplanner_cli", "solve", "--seed", "x"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": env_path})
    assert run.returncode == 2 and run.stderr.startswith("error:"), run.stderr
    assert not (tmp_path / "out").exists()
