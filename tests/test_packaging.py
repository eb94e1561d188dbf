"""``pip install .`` (not editable) ships what the planner reads at run time.

The configs and robots live at the top of the repository; a regular install copies them into
the package (pyproject.toml, ``[tool.setuptools.package-dir]``). The test builds the wheel,
installs it alone into a folder, and plans from another folder with that copy: it fails if a
config or URDF is not package data, or if the code looks for it beside the source tree.
"""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # a wheel build and an install

ROOT = Path(__file__).resolve().parent.parent
PROJECT_VERSION = (ROOT / "pyproject.toml").read_text().split('version = "', 1)[1].split('"')[0]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    wheels = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w",
                            str(wheels), str(ROOT)], capture_output=True, text=True,
                           timeout=600, cwd=wheels)
    if build.returncode != 0:
        if os.environ.get("CI"):
            pytest.fail(f"pip wheel failed: {build.stderr[-2000:]}")
        pytest.skip("cannot build the wheel here (no build backend reachable)")
    wheel, = wheels.glob("ffplanner-*.whl")
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(target), str(wheel)], check=True, capture_output=True, timeout=300)
    return wheel, target


def test_the_wheel_holds_the_configs_and_the_robots(installed):
    wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {f"planner/_data/configs/{p.name}" for p in (ROOT / "configs").glob("*.toml")}
    shipped |= {f"planner/_data/robots/{p.name}" for p in (ROOT / "robots").glob("*.urdf")}
    shipped |= {f"planner/_data/robots/{p.name}" for p in (ROOT / "robots").glob("*.srdf")}
    assert len(shipped) >= 6 and shipped <= names
    assert {"planner/py.typed", "planner/results/result.schema.json", "ffplanner_cli.py"} <= names
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "[console_scripts]\nffplanner = ffplanner_cli:main" in text


def test_the_installed_console_script_says_the_installed_version(installed, tmp_path):
    _, target = installed
    env = dict(os.environ, PYTHONPATH=str(target))
    run = subprocess.run([str(target / "bin" / "ffplanner"), "--version"], capture_output=True,
                         text=True, cwd=tmp_path, env=env, timeout=60)
    assert run.returncode == 0 and run.stdout == f"ffplanner {PROJECT_VERSION}\n", run.stderr


def test_the_installed_planner_runs_from_another_folder(installed, tmp_path):
    _, target = installed
    env = dict(os.environ, PYTHONPATH=str(target))
    where = subprocess.run([sys.executable, "-c", "import planner; print(planner.__file__)"],
                           capture_output=True, text=True, cwd=tmp_path, env=env, check=True)
    assert Path(where.stdout.strip()).is_relative_to(target)  # the copy, not the checkout
    run = subprocess.run([sys.executable, "-m", "planner.solve", "--generations", "1",
                          "--workers", "1", "--quiet", "--out", "plan"], capture_output=True,
                         text=True, cwd=tmp_path, env=env, timeout=600)
    assert run.returncode == 0, run.stderr
    doc = json.loads((tmp_path / "plan" / "result.json").read_text())
    assert Path(doc["robot"]).is_relative_to(target) and doc["reached"]
    # no pyproject.toml beside an installed package: the version is the distribution's metadata
    assert doc["ffplanner"] == PROJECT_VERSION
