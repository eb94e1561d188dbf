"""A composed arm URDF carries its config: ``--robot OUT/ur5_on_satellite.urdf`` plans like ur5."""

import dataclasses
import json

import numpy as np
import pytest

import planner
from planner import solve
from planner.config.files import PAPER_CONFIG, companion_config, load_settings
from planner.core.errors import ConfigError


@pytest.fixture(scope="module")
def composed(tmp_path_factory):
    """``--robot ur5`` evaluating its straight-line path (no search: the default method's
    attitude stage takes minutes; the composed URDF and its config are written all the same)."""
    out = tmp_path_factory.mktemp("ur5")
    line = planner.load_problem(robot="ur5").trajectory.neutral_shape()
    args = ["--coefficients", *map(repr, line.tolist()), "--workers", "1", "--quiet"]
    # 3: the clearance (docs/collision.md)
    assert solve.main(["--robot", "ur5", "--out", str(out / "OUT"), *args]) in (0, 3)
    return out, args


def test_the_cli_writes_the_config_beside_the_composed_urdf(composed):
    out, _ = composed
    urdf = out / "OUT" / "ur5_on_satellite.urdf"
    assert urdf.is_file() and companion_config(urdf).is_file()
    by_path = load_settings(robot=str(urdf))
    by_name = load_settings(robot="ur5")
    for field in dataclasses.fields(by_name.task):
        a, b = getattr(by_path.task, field.name), getattr(by_name.task, field.name)
        assert np.array_equal(a, b) if a is not None else b is None, field.name
    assert by_path.ee_frame == by_name.ee_frame
    assert by_path.robot == str(urdf.resolve())
    assert by_path.sources[-1] == str(companion_config(urdf))


def test_planning_the_composed_urdf_by_its_path_is_planning_ur5(composed, monkeypatch):
    out, args = composed
    monkeypatch.chdir(out)  # the README's relative paths
    assert solve.main(["--robot", "OUT/ur5_on_satellite.urdf", "--out", "again", *args]) in (0, 3)
    first = json.loads((out / "OUT" / "result.json").read_text())
    again = json.loads((out / "again" / "result.json").read_text())
    for key in ("ee_target", "joint_initial", "joint_final", "coefficients", "fitness"):
        assert again[key] == first[key], key
    # the composed URDF is not rewritten when planned by its path
    assert not (out / "again" / "ur5_on_satellite.urdf").exists()


def test_an_explicit_config_wins_over_the_companion(composed, tmp_path):
    out, _ = composed
    config = tmp_path / "mine.toml"
    config.write_text("[task]\nduration = 5.0\n")
    settings = load_settings(config, str(out / "OUT" / "ur5_on_satellite.urdf"))
    assert settings.task.duration == 5.0
    np.testing.assert_array_equal(settings.task.target_position,
                                  load_settings(PAPER_CONFIG).task.target_position)


def test_a_broken_companion_is_named(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text("<robot name='arm'/>")
    companion_config(urdf).write_text("[task]\nduration = -1.0\n")
    with pytest.raises(ConfigError, match="arm.toml.*duration"):
        load_settings(robot=str(urdf))
