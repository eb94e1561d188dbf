"""Bad input, interruption, atomic output and reproducibility of ``python -m planner.solve``.

Every bad input, whatever the entry point (command line, config, URDF), must end with exit code
2, exactly one line on stderr that starts with ``error:`` and names the problem, no traceback,
and nothing written to the output folder. Most cases call :func:`planner.cli.solve.main` in-process
(``capfd`` also sees what C++ code writes to file descriptor 2); a few run the real command.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import planner.core.io
from planner.cli.solve import main
from planner.config.assemble import build_problem
from planner.config.files import PAPER_CONFIG, load_settings
from planner.core.errors import (
    ConfigError,
    OutputError,
    PlannerError,
    RobotDescriptionError,
    TaskError,
)
from planner.core.io import atomic_write_json, json_text
from planner.dynamics.rollout import Discretization
from planner.model.robot import load_robot
from planner.problem.task import Task
from planner.results.document import TIMING_FIELDS
from planner.solve.plan import evaluate_coefficients, optimize

PAPER = load_settings(PAPER_CONFIG)
PAPER_URDF = Path(PAPER.robot)
#: Seconds a subprocess may take for work that normally takes well under one.
SLACK = 60


@pytest.fixture(scope="module")
def paper_robot():
    return load_robot(PAPER_URDF, PAPER.ee_frame)


@pytest.fixture(scope="module")
def paper_problem(paper_robot):
    # Few Magnus steps: these tests check error handling, not accuracy.
    return build_problem(paper_robot, PAPER.task, discretization=Discretization(steps=4))


def _snapshot(folder: Path):
    """Names and contents of everything under ``folder`` (None if it does not exist)."""
    if not folder.exists():
        return None
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def assert_bad_input(capfd, argv, out: Path, *words):
    """Run the CLI in-process; check exit 2, one ``error:`` line naming ``words``, no output."""
    before = _snapshot(out)
    code = main([*argv, "--out", str(out), "--quiet"])
    captured = capfd.readouterr()
    lines = captured.err.splitlines()
    assert code == 2, captured.err
    assert len(lines) == 1, f"expected one line on stderr, got:\n{captured.err}"
    assert lines[0].startswith("error: "), lines[0]
    for word in words:
        assert word in lines[0], f"{word!r} not in {lines[0]!r}"
    assert "Traceback" not in captured.err + captured.out
    assert captured.out == ""
    assert _snapshot(out) == before, "bad input changed the output folder"
    return lines[0]


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def urdf_variant(tmp_path: Path, name: str, edit) -> Path:
    return write(tmp_path / name, edit(PAPER_URDF.read_text()))


# --- URDF -------------------------------------------------------------------------------------

def _first_revolute_name(text: str) -> str:
    return re.search(r'<joint name="([^"]+)" type="revolute"', text).group(1)


URDF_CASES = {
    "truncated": (lambda t: t[: len(t) // 2], ["not valid XML"]),
    "not-xml": (lambda t: "this is not a robot description\n", ["not valid XML"]),
    "empty": (lambda t: "", ["not valid XML"]),
    "wrong-root": (lambda t: "<html><body/></html>", ["<html>", "<robot>"]),
    "no-movable-joint": (lambda t: t.replace('type="revolute"', 'type="fixed"'),
                         ["no movable joint"]),
    "continuous-joint": (lambda t: t.replace('type="revolute"', 'type="continuous"', 1),
                         ["continuous", "revolute"]),
    "floating-joint": (lambda t: t.replace('type="revolute"', 'type="floating"', 1),
                       ["floating", "revolute"]),
    "no-limits": (lambda t: re.sub(r"<limit [^>]*/>", "", t, count=1), ["limit"]),
    "inverted-limits": (lambda t: re.sub(r'lower="[^"]*" upper="[^"]*"',
                                         'lower="1" upper="-1"', t, count=1),
                        ["limits", "lower < upper"]),
    # Well-formed XML that urdfdom rejects: its own C++ message must not leak onto stderr.
    "missing-child-link": (lambda t: re.sub(r'<child link="[^"]+"/>', '<child link="nolink"/>',
                                            t, count=1), ["nolink"]),
    # Physically meaningless robots (planner.model.validation), caught before urdfdom reads them.
    "negative-link-mass": (lambda t: _link1(t, '<mass value="4.239"/>', '<mass value="-4"/>'),
                           ["link1", "mass"]),
    "zero-link-mass": (lambda t: _link1(t, '<mass value="4.239"/>', '<mass value="0"/>'),
                       ["link1", "mass 0"]),
    "nan-link-mass": (lambda t: _link1(t, '<mass value="4.239"/>', '<mass value="nan"/>'),
                      ["link1", "mass"]),
    "inf-link-mass": (lambda t: _link1(t, '<mass value="4.239"/>', '<mass value="inf"/>'),
                      ["link1", "mass"]),
    "zero-base-mass": (lambda t: t.replace('<mass value="500"/>', '<mass value="0"/>'),
                       ["base link 'base'", "mass"]),
    "no-base-inertial": (lambda t: re.sub(r"<inertial>.*?</inertial>", "", t, count=1,
                                          flags=re.S), ["base link 'base'", "<inertial>"]),
    "no-inertial-at-all": (lambda t: re.sub(r"<inertial>.*?</inertial>", "", t, flags=re.S),
                           ["base link 'base'", "<inertial>"]),
    "not-positive-definite": (lambda t: _link1(t, 'ixx="0.0168"', 'ixx="-0.0168"'),
                              ["link1", "positive definite"]),
    "triangle-inequality": (lambda t: _link1(t, 'izz="0.0009"', 'izz="0.09"'),
                            ["link1", "triangle inequality"]),
    "nan-inertia": (lambda t: _link1(t, 'ixy="0"', 'ixy="nan"'), ["link1", "ixy"]),
    "zero-axis": (lambda t: t.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1),
                  ["joint1", "zero axis"]),
    "nan-axis": (lambda t: t.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 nan 1"/>', 1),
                 ["joint1", "axis"]),
    "inf-joint-origin": (lambda t: t.replace('<origin xyz="0 0 2.2"', '<origin xyz="0 0 inf"', 1),
                         ["joint1", "origin"]),
    "nan-inertial-origin": (lambda t: _link1(t, '<origin xyz="0 0 -0.1"',
                                             '<origin xyz="0 nan -0.1"'), ["link1", "origin"]),
    "huge-joint-limits": (lambda t: re.sub(r'lower="[^"]*" upper="[^"]*"',
                                           'lower="-1e300" upper="1e300"', t, count=1),
                          ["joint1", "limits", "+-10000"]),
    "mimic-joint": (lambda t: t.replace('<axis xyz="0 0 1"/>',
                                        '<axis xyz="0 0 1"/><mimic joint="joint2"/>', 1),
                    ["joint1", "mimic"]),
}


def _link1(text: str, old: str, new: str) -> str:
    """Replace the first ``old`` after ``<link name="link1">`` by ``new``."""
    head, tail = text.split('<link name="link1">', 1)
    assert old in tail
    return head + '<link name="link1">' + tail.replace(old, new, 1)


@pytest.mark.parametrize("case", URDF_CASES, ids=list(URDF_CASES))
def test_malformed_urdf(case, tmp_path, capfd):
    edit, words = URDF_CASES[case]
    urdf = urdf_variant(tmp_path, f"{case}.urdf", edit)
    if case in ("continuous-joint", "floating-joint"):
        words = [*words, _first_revolute_name(PAPER_URDF.read_text())]
    assert_bad_input(capfd, ["--robot", str(urdf)], tmp_path / "out", str(urdf), *words)


def test_missing_urdf(tmp_path, capfd):
    missing = tmp_path / "nope.urdf"
    assert_bad_input(capfd, ["--robot", str(missing)], tmp_path / "out",
                     "URDF not found", "nope.urdf")


def test_urdf_is_a_folder(tmp_path, capfd):
    assert_bad_input(capfd, ["--robot", str(tmp_path)], tmp_path / "out", "folder, not a file")


def test_unreadable_urdf(tmp_path, capfd):
    urdf = tmp_path / "binary.urdf"
    urdf.write_bytes(b"\xff\xfe\x00<robot" + bytes(range(128, 256)))
    assert_bad_input(capfd, ["--robot", str(urdf)], tmp_path / "out", "cannot read URDF",
                     "binary.urdf")


def test_unknown_end_effector_frame(tmp_path, capfd):
    config = write(tmp_path / "ee.toml", '[robot]\nee_frame = "gripper"\n')
    assert_bad_input(capfd, ["--config", str(config)], tmp_path / "out",
                     "no frame 'gripper'", PAPER.ee_frame)


def test_urdf_in_config_relative_to_config(tmp_path, capfd):
    config = write(tmp_path / "c.toml", '[robot]\nurdf = "robots/missing.urdf"\n')
    assert_bad_input(capfd, ["--config", str(config)], tmp_path / "out",
                     "URDF not found", str(tmp_path / "robots" / "missing.urdf"))


# --- config files -----------------------------------------------------------------------------

def test_missing_config(tmp_path, capfd):
    assert_bad_input(capfd, ["--config", str(tmp_path / "nope.toml")], tmp_path / "out",
                     "config file not found", "nope.toml")


def test_config_is_a_folder(tmp_path, capfd):
    assert_bad_input(capfd, ["--config", str(tmp_path)], tmp_path / "out", "folder")


@pytest.mark.parametrize("text", ["this is not TOML\n", "[task\nduration = 3\n",
                                  "[task]\nduration = \n", "[task]\nduration = 1\nduration = 2\n"],
                         ids=["prose", "unclosed-table", "no-value", "duplicate-key"])
def test_config_not_toml(text, tmp_path, capfd):
    config = write(tmp_path / "bad.toml", text)
    assert_bad_input(capfd, ["--config", str(config)], tmp_path / "out",
                     "bad.toml", "not valid TOML")


def test_config_not_utf8(tmp_path, capfd):
    config = tmp_path / "bin.toml"
    config.write_bytes(b"\xff\xfe[task]\n")
    assert_bad_input(capfd, ["--config", str(config)], tmp_path / "out", "not valid TOML")


CONFIG_CASES = {
    # misspelled / unknown keys and sections
    "misspelled-key": ("[task]\ndurration = 3.0\n",
                       ["unknown key 'durration'", "did you mean 'duration'", "rate_limit"]),
    "unknown-key": ("[objective]\nK_z = 1.0\n", ["unknown key 'K_z'", "[objective]", "K_acc"]),
    "misspelled-section": ("[taks]\nduration = 3.0\n",
                           ["unknown section [taks]", "did you mean 'task'"]),
    "key-outside-section": ("duration = 3.0\n", ["'duration'", "[task]"]),
    "section-not-table": ("task = 3\n", ["[task] table"]),
    # wrong types
    "string-for-number": ('[task]\nduration = "8"\n', ["[task] duration", "number", "'8'"]),
    "bool-for-number": ("[objective]\nK_p = true\n", ["K_p", "number"]),
    "number-for-list": ("[task]\nbase_position = 5\n", ["base_position", "list"]),
    "list-wrong-length": ("[task]\nbase_position = [0.0, 1.0]\n", ["base_position", "3"]),
    "string-in-list": ('[task]\ntarget_position = [0.1, "x", 0.2]\n', ["target_position[1]"]),
    "float-for-integer": ("[rollout]\nsteps = 2.5\n", ["steps", "integer"]),
    "number-for-string": ("[robot]\nee_frame = 3\n", ["ee_frame", "string"]),
    "date-for-number": ("[task]\nduration = 1979-05-27\n", ["duration", "number"]),
    # non-finite numbers
    "nan-duration": ("[task]\nduration = nan\n", ["[task] duration", "finite", "nan"]),
    "nan-in-list": ("[task]\nbase_position = [0.0, nan, 0.0]\n", ["base_position[1]", "finite"]),
    "inf-weight": ("[objective]\nK_q = inf\n", ["K_q", "finite"]),
    "nan-bound": ("[search]\nbound = -nan\n", ["bound", "finite"]),
    # values out of range
    "zero-duration": ("[task]\nduration = 0\n", ["duration", "> 0"]),
    "negative-duration": ("[task]\nduration = -1.5\n", ["duration", "> 0"]),
    "zero-rate-limit": ("[task]\nrate_limit = 0.0\n", ["rate_limit", "> 0"]),
    "negative-generations": ("[optimizer]\ngenerations = -1\n", ["generations", ">= 0"]),
    "negative-seed": ("[optimizer]\nseed = -1\n", ["seed", ">= 0"]),
    "zero-steps": ("[rollout]\nsteps = 0\n", ["steps", "between 1 and"]),
    # numbers that pass a type check but cannot be computed with (planner.core.ranges)
    "integer-over-4300-digits": ("[optimizer]\nseed = " + "9" * 5000 + "\n", ["4300"]),
    "integer-too-large-for-a-float": ("[task]\nduration = " + "9" * 400 + "\n",
                                      ["[task] duration", "too large", "400 digits"]),
    "huge-integer-in-a-list": ("[task]\nbase_position = [0.0, " + "9" * 400 + ", 0.0]\n",
                               ["base_position[1]", "too large"]),
    "steps-int64-max": ("[rollout]\nsteps = 9223372036854775807\n",
                        ["[rollout] steps", "between 1 and 10000", "9223372036854775807"]),
    "steps-over-memory": ("[rollout]\nsteps = 10000000\n", ["[rollout] steps", "10000"]),
    "steps-astronomical": ("[rollout]\nsteps = " + "9" * 60 + "\n",
                           ["[rollout] steps", "60 digits"]),
    "duration-1e300": ("[task]\nduration = 1e300\n", ["[task] duration", "must lie in", "1e+300"]),
    "duration-subnormal": ("[task]\nduration = 5e-324\n", ["[task] duration", "must lie in"]),
    "bound-1e300": ("[search]\nbound = 1e300\n", ["[search] bound", "must lie in"]),
    "rate-limit-1e300": ("[task]\nrate_limit = 1e300\n", ["rate_limit", "must lie in"]),
    "base-position-1e300": ("[task]\nbase_position = [0.0, 1e300, 0.0]\n",
                            ["base_position", "too far", "1e+06"]),
    "target-position-1e300": ("[task]\ntarget_position = [1e300, 0.0, 0.0]\n",
                              ["target_position", "too far"]),
    "clearance-10-m": ("[task]\nclearance = 10\n",
                       ["[task] clearance", "must lie in [0, 1] m", "got 10 m"]),
    "clearance-negative": ("[task]\nclearance = -0.01\n", ["[task] clearance", ">= 0"]),
    "weight-1e-300": ("[objective]\nK_p = 1e-300\n", ["K_p", "must lie in"]),
    "bad-order": ("[rollout]\norder = 5\n", ["order", "4 or 6"]),
    "unknown-optimizer": ('[optimizer]\nname = "psoo"\n', ["psoo", "[optimizer] name", "mspso"]),
    "two-targets": ("[task]\ntarget_position = [0.1, 0.2, 0.3]\ntarget_joints = [0.0]\n",
                    ["only one of target_position and target_joints"]),
    # the task against the robot
    "joint-initial-count": ("[task]\njoint_initial = [0.0, 0.0, 0.0]\n",
                            ["joint_initial", "3 values", "6 joints"]),
    "joint-initial-empty": ("[task]\njoint_initial = []\n", ["joint_initial", "0 values"]),
    "joint-initial-above-limit": ("[task]\njoint_initial = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]\n",
                                  ["joint_initial", "10 rad", "outside the URDF limits"]),
    "joint-initial-below-limit": ("[task]\njoint_initial = [-10.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
                                  ["joint_initial", "-10 rad", "outside the URDF limits"]),
    "target-joints-count": ("[task]\ntarget_joints = [0.1, 0.2]\n", ["target_joints", "6"]),
    "target-joints-outside": ("[task]\ntarget_joints = [0.0, 0.0, 0.0, 0.0, 9.0, 0.0]\n",
                              ["target_joints", "outside the URDF limits"]),
    "non-unit-quaternion": ("[task]\nbase_quaternion_wxyz = [1.0, 1.0, 0.0, 0.0]\n",
                            ["base_quaternion_wxyz", "unit quaternion", "1.41421"]),
    "zero-quaternion": ("[task]\nbase_quaternion_wxyz = [0.0, 0.0, 0.0, 0.0]\n",
                        ["base_quaternion_wxyz", "unit quaternion", "norm is 0"]),
    "non-unit-desired-quaternion": ("[task]\ndesired_base_quaternion_wxyz = [0.5, 0, 0, 0]\n",
                                    ["desired_base_quaternion_wxyz", "unit quaternion"]),
    "target-out-of-reach": ("[task]\ntarget_position = [100.0, 0.0, 0.0]\n",
                            ["target_position", "out of reach", "m away"]),
    "unknown-target-ik": ("[task]\ntarget_ik = \"closest\"\n",
                          ["target_ik", "nearest, min_base_offset", "closest"]),
    "target-ik-with-joints": ("[task]\ntarget_ik = \"min_base_offset\"\n"
                              "target_joints = [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
                              ["target_ik", "target_joints"]),
    "target-ik-not-a-string": ("[task]\ntarget_ik = 3\n", ["target_ik", "string"]),
    "polish-negative": ("[optimizer]\npolish_evaluations = -1\n", ["polish_evaluations"]),
    # a base that starts moving (docs/momentum.md)
    "base-twist-nan": ("[task]\nbase_twist = [nan, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
                       ["base_twist[0]", "finite", "nan"]),
    "base-twist-inf": ("[task]\nbase_twist = [0.0, 0.0, 0.0, 0.0, inf, 0.0]\n",
                       ["base_twist[4]", "finite", "inf"]),
    "base-twist-count": ("[task]\nbase_twist = [0.0, 0.0, 0.0]\n",
                         ["base_twist", "6 numbers", "got 3"]),
    "base-twist-not-a-list": ("[task]\nbase_twist = \"slow\"\n", ["base_twist", "list"]),
    "base-twist-too-fast": ("[task]\nbase_twist = [8.0, 8.0, 0.0, 0.0, 0.0, 0.0]\n",
                            ["[task] base_twist", "11.3137 m/s", "above 10 m/s"]),
    "base-twist-deg-per-s": ("[task]\nbase_twist = [0.0, 0.0, 0.0, 0.0, 0.0, 5.0]\n",
                             ["[task] base_twist", "5 rad/s", "above 1 rad/s"]),
    "unknown-desired-base": ("[task]\ndesired_base = \"final\"\n",
                             ["desired_base", "'initial', 'drift'", "'final'"]),
    "base-twist-minimum-time": ("[task]\nbase_twist = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]\n"
                                "duration = \"min\"\n", ["base_twist", "fixed duration"]),
    "base-twist-paper-reach": ("[task]\nbase_twist = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]\n"
                               "reach = \"paper\"\n", ["base_twist", "reach = \"exact\""]),
}


@pytest.mark.parametrize("case", CONFIG_CASES, ids=list(CONFIG_CASES))
def test_bad_config_value(case, tmp_path, capfd):
    text, words = CONFIG_CASES[case]
    config = write(tmp_path / f"{case}.toml", text)
    assert_bad_input(capfd, ["--config", str(config)], tmp_path / "out", *words)


def test_bad_input_leaves_existing_output_folder_unchanged(tmp_path, capfd):
    out = tmp_path / "out"
    out.mkdir()
    write(out / "result.json", '{"from": "an earlier run"}\n')
    config = write(tmp_path / "c.toml", "[task]\nduration = -2.0\n")
    assert_bad_input(capfd, ["--config", str(config)], out, "duration")
    assert (out / "result.json").read_text() == '{"from": "an earlier run"}\n'


# --- command-line arguments -------------------------------------------------------------------

ARG_CASES = {
    "coefficients-count": (["--coefficients", "1", "2", "3"], ["12 coefficients", "got 3"]),
    "coefficients-non-numeric": (["--coefficients", *["0"] * 11, "abc"], ["numbers", "'abc'"]),
    "coefficients-nan": (["--coefficients", "nan", *["0"] * 11], ["coefficients", "finite"]),
    "coefficients-none": (["--coefficients", "--quiet"], ["--coefficients needs"]),
    "coefficients-1e308": (["--coefficients", "1e308", *["0"] * 11],
                           ["coefficient 1", "1e+308", "t_f^6"]),
    "coefficients-overflow-after-scaling": (["--coefficients", "0", "1e303", *["0"] * 10],
                                            ["coefficient 2", "t_f^7", "inf"]),
    "workers-over-the-cap": (["--workers", "100000"], ["--workers", "at most"]),
    "unknown-optimizer": (["--optimizer", "adam"], ["'adam'", "mspso, pso, sapso"]),
    "negative-generations": (["--generations", "-1"], ["--generations", ">= 0"]),
    "non-integer-generations": (["--generations", "2.5"], ["--generations", "integer", "2.5"]),
    "negative-seed": (["--seed", "-4"], ["--seed", ">= 0"]),
    "non-integer-seed": (["--seed", "x"], ["--seed", "integer"]),
    "zero-workers": (["--workers", "0"], ["--workers", ">= 1"]),
    "unknown-flag": (["--generatoins", "3"], ["unrecognized arguments", "--generatoins"]),
    "missing-value": (["--generations"], ["--generations", "expected one argument"]),
    "stray-positional": (["paper.toml"], ["unrecognized arguments", "paper.toml"]),
    # a single-value option given twice: refused, not the last one kept in silence
    "seed-twice": (["--seed", "1", "--seed", "2"], ["--seed given twice"]),
    "seed-abbreviated-twice": (["--se", "1", "--seed", "2"], ["--seed given twice"]),
    "seed-equals-twice": (["--seed=1", "--seed", "2"], ["--seed given twice"]),
    "generations-twice": (["--generations", "1", "--generations", "2"],
                          ["--generations given twice"]),
    "workers-twice": (["--workers", "1", "--workers", "1"], ["--workers given twice"]),
    "optimizer-twice": (["--optimizer", "pso", "--optimizer", "cma"],
                        ["--optimizer given twice"]),
    "config-twice": (["--config", "a.toml", "--config", "b.toml"], ["--config given twice"]),
    "robot-twice": (["--robot", "ur5", "--robot", "panda"], ["--robot given twice"]),
    "out-twice": (["--out", "elsewhere"], ["--out given twice"]),
    "export-twice": (["--export", "10", "--export", "20"], ["--export given twice"]),
    "format-twice": (["--plots", "--format", "png", "--format", "svg"],
                     ["--format given twice"]),
    "target-twice": (["--target", "1", "2", "3", "--target", "1", "2", "3"],
                     ["--target given twice"]),
    "coefficients-twice": (["--coefficients", *["0"] * 12, "--coefficients", *["0"] * 12],
                           ["--coefficients given twice"]),
    "empty-optimizer": (["--optimizer", ""], ["unknown optimizer ''", "--optimizer", "mspso"]),
}


@pytest.mark.parametrize("case", ARG_CASES, ids=list(ARG_CASES))
def test_bad_argument(case, tmp_path, capfd):
    argv, words = ARG_CASES[case]
    if case == "missing-value":  # the value-less flag must come last
        before = _snapshot(tmp_path / "out")
        code = main(["--out", str(tmp_path / "out"), *argv])
        err = capfd.readouterr().err
        assert code == 2 and len(err.splitlines()) == 1 and err.startswith("error: ")
        assert all(w in err for w in words) and "Traceback" not in err
        assert _snapshot(tmp_path / "out") == before
        return
    assert_bad_input(capfd, argv, tmp_path / "out", *words)


def test_output_path_is_a_file(tmp_path, capfd):
    target = write(tmp_path / "taken", "not a folder\n")
    assert_bad_input(capfd, ["--generations", "1"], target, "is a file", str(target))
    assert target.read_text() == "not a folder\n"


@pytest.mark.parametrize("below", ["sub", "sub/deeper"])
def test_output_path_cannot_be_created(below, tmp_path, capfd):
    # We may run as root, for whom permissions do not stop writes: put --out under a file.
    blocker = write(tmp_path / "blocker", "x\n")
    out = blocker / below
    assert_bad_input(capfd, ["--generations", "1"], out, "cannot create output folder",
                     str(blocker))
    assert blocker.read_text() == "x\n"


def test_help_exits_zero(capfd):
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    assert "--coefficients" in capfd.readouterr().out


# --- the Python API raises PlannerError subclasses ---------------------------------------------

def test_api_errors(tmp_path, paper_robot, paper_problem):
    with pytest.raises(RobotDescriptionError, match="URDF not found"):
        load_robot(tmp_path / "missing.urdf")
    with pytest.raises(RobotDescriptionError, match="no frame 'hand'"):
        load_robot(PAPER_URDF, "hand")
    with pytest.raises(ConfigError, match="did you mean 'duration'"):
        load_settings(write(tmp_path / "c.toml", "[task]\nduraton = 2.0\n"))
    task = {f.name: getattr(PAPER.task, f.name) for f in dataclasses.fields(PAPER.task)}
    with pytest.raises(TaskError, match="unit quaternion"):
        Task(**{**task, "base_quaternion_wxyz": [0, 0, 0, 0]})
    with pytest.raises(TaskError, match="duration"):
        Task(**{**task, "duration": 0.0})
    with pytest.raises(TaskError, match="duration"):
        Task(**{**task, "duration": float("nan")})
    with pytest.raises(TaskError, match="joint_initial"):
        build_problem(paper_robot, Task(**{**task, "joint_initial": [0.0] * 5}))
    with pytest.raises(TaskError, match="unknown optimizer"):
        optimize(paper_problem, "nope")
    with pytest.raises(TaskError, match="generations"):
        optimize(paper_problem, "pso", generations=-1)
    with pytest.raises(TaskError, match="expected 12 coefficients"):
        evaluate_coefficients(paper_problem, [0.0] * 3)
    for error in (RobotDescriptionError, ConfigError, TaskError, OutputError):
        assert issubclass(error, PlannerError)


# --- non-finite objective values --------------------------------------------------------------

def test_non_finite_rows_score_plus_inf(paper_problem):
    x = np.zeros((7, paper_problem.dimension))
    x[1, 0] = np.nan
    x[2, 3] = np.inf
    x[3, 2] = -np.inf
    x[4] = 1e300
    x[5] = 1e308
    x[6] = -1e200
    f = paper_problem.objective(x)
    assert f.shape == (7,)
    assert np.isfinite(f[0])
    assert np.all(f[1:] == np.inf)


class NanForSomeRows:
    """The paper problem whose objective returns nan (or -inf) for some rows."""

    def __init__(self, problem):
        self.problem = problem
        self.calls = 0

    def __getattr__(self, name):
        if name == "problem":
            raise AttributeError(name)
        return getattr(self.problem, name)

    def __call__(self, x):
        self.calls += 1
        f = np.array(self.problem.objective(x), dtype=float)
        f[::3] = np.nan
        f[1::7] = -np.inf
        return f


def test_optimize_survives_nan_objective(paper_problem):
    wrapped = NanForSomeRows(paper_problem)
    plan = optimize(wrapped, "mspso", seed=1, generations=2, workers=1)
    assert wrapped.calls >= 3
    result = plan.optimization
    assert result.status == "max_generations" and result.generations == 2
    assert np.isfinite(result.fun) and result.fun > 0
    assert np.all(np.isfinite(plan.x))


class InterruptAtCall(NanForSomeRows):
    """The paper problem whose objective raises KeyboardInterrupt at call number ``at``."""

    def __init__(self, problem, at):
        super().__init__(problem)
        self.at = at

    def __call__(self, x):
        self.calls += 1
        if self.calls >= self.at:
            raise KeyboardInterrupt
        return self.problem.objective(x)


@pytest.mark.parametrize("at", [1, 6], ids=["during-initialisation", "during-search"])
def test_interrupt_in_process(at, tmp_path, capfd, monkeypatch):
    import planner.cli.solve

    real_build = planner.cli.solve.problem_from_settings
    monkeypatch.setattr(planner.cli.solve, "problem_from_settings",
                        lambda *a, **k: InterruptAtCall(real_build(*a, **k), at))
    out = tmp_path / "out"
    code = main(["--generations", "50", "--workers", "1", "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 130 and "Traceback" not in err
    if at == 1:  # no point evaluated yet: there is no plan to save
        assert err.splitlines() == ["interrupted before a plan existed; result.json not written"]
        assert not out.exists()
    else:
        doc = json.loads((out / "result.json").read_text())
        assert doc["interrupted"] is True and doc["status"] == "interrupted"
        assert 0 < doc["generations"] < 50
        assert np.isfinite(doc["fitness"]) and _leftovers(out) == []


# --- atomic output ----------------------------------------------------------------------------

def _leftovers(folder: Path):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


class _HalfWriter:
    """A file object that writes half of what it is given, then fails (e.g. disk full)."""

    def __init__(self, fh, error):
        self.fh, self.error = fh, error

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()
        return False

    def write(self, data):
        self.fh.write(data[: len(data) // 2])
        self.fh.flush()
        raise self.error

    def __getattr__(self, name):
        return getattr(self.fh, name)


@pytest.mark.parametrize("error", [OSError(errno.ENOSPC, "No space left on device"),
                                   KeyboardInterrupt()], ids=["disk-full", "ctrl-c"])
def test_atomic_write_never_leaves_half_a_file(error, tmp_path, monkeypatch):
    target = tmp_path / "result.json"
    atomic_write_json(target, {"run": 1})
    real_fdopen = os.fdopen
    monkeypatch.setattr(planner.core.io.os, "fdopen",
                        lambda fd, mode: _HalfWriter(real_fdopen(fd, mode), error))
    expected = OutputError if isinstance(error, OSError) else KeyboardInterrupt
    with pytest.raises(expected):
        atomic_write_json(target, {"run": 2, "data": list(range(1000))})
    monkeypatch.undo()
    assert json.loads(target.read_text()) == {"run": 1}  # the old file, whole
    assert _leftovers(tmp_path) == []
    atomic_write_json(tmp_path / "new.json", {"run": 3})
    assert json.loads((tmp_path / "new.json").read_text()) == {"run": 3}


@pytest.mark.slow
def test_failed_result_write_leaves_no_result(tmp_path, capfd, monkeypatch):
    out = tmp_path / "out"
    real_replace = os.replace

    def failing_replace(src, dst):
        if Path(dst).name == "result.json":
            raise OSError(errno.EIO, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(planner.core.io.os, "replace", failing_replace)
    code = main(["--config", str(PAPER_CONFIG), "--generations", "1", "--workers", "1",
                 "--optimizer", "pso", "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 2
    assert err.splitlines() == [f"error: cannot write {out / 'result.json'}: Input/output error"]
    assert not out.exists(), "a failed run left a new output folder behind"
    assert _leftovers(tmp_path) == []


def test_json_text_is_standard_json():
    text = json_text({"fitness": float("inf"), "history": [[1.5, float("nan")]], "n": 2})
    assert "Infinity" not in text and "NaN" not in text
    assert json.loads(text) == {"fitness": None, "history": [[1.5, None]], "n": 2}


# --- real processes ---------------------------------------------------------------------------

def _solve(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "planner.solve", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["missing", "missing-child-link"])
def test_bad_input_in_a_real_process(case, tmp_path):
    if case == "missing":
        urdf = tmp_path / "missing.urdf"
    else:
        urdf = urdf_variant(tmp_path, "broken.urdf", URDF_CASES[case][0])
    out = tmp_path / "out"
    proc = _solve("--robot", str(urdf), "--out", str(out))
    stdout, stderr = proc.communicate(timeout=SLACK)
    assert proc.returncode == 2
    assert stderr.splitlines() == [stderr.strip()] and stderr.startswith("error: ")
    assert str(urdf) in stderr and "Traceback" not in stderr
    assert stdout == ""
    assert not out.exists()


def _children(pid: int) -> set[int]:
    found = set()
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as fh:
            found.update(int(c) for c in fh.read().split())
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs Linux /proc")
@pytest.mark.parametrize("whole_group", [False, True], ids=["main-process", "process-group"])
def test_ctrl_c_saves_best_plan_and_stops_workers(whole_group, tmp_path):
    out = tmp_path / "out"
    proc = _solve("--workers", "3", "--generations", "1000", "--out", str(out), "--quiet",
                  start_new_session=True)  # this process and two workers
    try:
        deadline = time.monotonic() + SLACK
        workers: set[int] = set()  # and the refine's paper start, in the background meanwhile
        while len(workers) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            workers = _children(proc.pid)
        assert len(workers) == 3, "the worker pool did not start"
        time.sleep(1.0)  # let the search run a few generations
        assert proc.poll() is None, "the search ended before it could be interrupted"
        sent = time.monotonic()
        if whole_group:  # what a terminal's Ctrl-C does
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=15)
        elapsed = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr
    assert elapsed < 5.0
    assert "Traceback" not in stderr
    doc = json.loads((out / "result.json").read_text())
    assert doc["interrupted"] is True and doc["status"] == "interrupted"
    assert np.isfinite(doc["fitness"])
    assert 0 <= doc["generations"] < 1000
    assert len(doc["history"]) == doc["generations"] + 1
    assert _leftovers(out) == []
    time.sleep(0.2)
    assert not [pid for pid in workers if _alive(pid)], "worker processes survived"


@pytest.mark.slow
def test_same_seed_same_result_whatever_the_workers(tmp_path):
    texts = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        proc = _solve("--seed", "7", "--generations", "3", "--workers", str(workers),
                      "--out", str(out), "--quiet")
        _, stderr = proc.communicate(timeout=SLACK)
        assert proc.returncode == 0, stderr
        texts[workers] = (out / "result.json").read_text()
    docs = {w: json.loads(t) for w, t in texts.items()}
    assert docs[1]["workers"] == 1 and docs[2]["workers"] == 2
    assert docs[1]["generations"] == 3 and docs[1]["seed"] == 7
    assert docs[1]["refine"]["evaluations"] > 0  # exact reach: the refine stage ran
    timing = tuple(f'  "{field}": ' for field in TIMING_FIELDS)
    stripped = {}
    for w, text in texts.items():
        lines = text.splitlines(keepends=True)
        assert [sum(line.startswith(t) for line in lines) for t in timing] == [1, 1]
        stripped[w] = "".join(line for line in lines if not line.startswith(timing))
    assert stripped[1] == stripped[2]
    for doc in docs.values():
        for field in TIMING_FIELDS:
            del doc[field]
    assert docs[1] == docs[2]
