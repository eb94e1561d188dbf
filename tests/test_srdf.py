"""``[robot] srdf``: the collision pairs an SRDF disables, its checks, and the shipped files."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER_URDF
from test_cli import assert_bad_input

from planner.cli.solve import main
from planner.collision.clearance import build_clearance_term
from planner.collision.geometry import build_collision_model, collision_pairs, load_geometry
from planner.config.assemble import robot_from_settings
from planner.config.files import (
    CONFIG_DIR,
    companion_config_text,
    composed_companion,
    load_settings,
    shipped_srdf,
)
from planner.core.errors import RobotDescriptionError
from planner.model.mount import mount_arm
from planner.model.robot import load_robot
from planner.model.srdf import read_disabled_pairs

#: The lists that were built into the planner before the SRDFs (link names, per robot).
BUILT_IN = {"paper": set(), "panda": set(),
            "ur5": {frozenset(("wrist_1_link", "wrist_3_link"))}}


def srdf(folder: Path, *pairs, name="extra.srdf") -> Path:
    path = folder / name
    entries = "".join(f'  <disable_collisions link1="{a}" link2="{b}" reason="User"/>\n'
                      for a, b in pairs)
    path.write_text(f'<?xml version="1.0"?>\n<robot name="r">\n{entries}</robot>\n')
    return path


def names(model) -> set:
    return {frozenset(pair) for pair in model.pair_names}


@pytest.mark.parametrize("robot", ["paper", "ur5", "panda"])
def test_shipped_srdfs_reproduce_the_built_in_lists(robot):
    settings = load_settings(robot=None if robot == "paper" else robot)
    loaded = robot_from_settings(settings)
    model = build_collision_model(loaded)
    everything = collision_pairs(loaded.model, load_geometry(loaded))
    objects = load_geometry(loaded).geometryObjects
    everything = {frozenset((objects[i].name.rsplit("_", 1)[0], objects[j].name.rsplit("_", 1)[0]))
                  for i, j in everything}
    assert everything - names(model) == BUILT_IN[robot]
    assert {frozenset(p) for p in loaded.disabled_pairs} == BUILT_IN[robot]
    if robot == "ur5":  # the shipped config names the shipped file
        assert settings.srdf == str(shipped_srdf("ur5")) and "srdf" in (
            CONFIG_DIR / "ur5.toml").read_text()


def test_an_srdf_removes_its_pairs_from_the_exact_check_and_the_proxy(tmp_path):
    plain = build_clearance_term(load_robot(PAPER_URDF), 0.02)
    assert frozenset(("base", "link3")) in names(plain.collision)
    robot = load_robot(PAPER_URDF, srdf=srdf(tmp_path, ("link3", "base"), ("link1", "link5")))
    term = build_clearance_term(robot, 0.02)
    assert names(plain.collision) - names(term.collision) == {
        frozenset(("base", "link3")), frozenset(("link1", "link5"))}
    assert len(term.collision.pairs) == len(plain.collision.pairs) - 2
    theta = np.random.default_rng(3).uniform(robot.lower, robot.upper, (5, robot.n_joints))
    assert term.proxy.distances(theta).shape == (5, len(term.collision.pairs))
    assert term.collision.distances(theta).shape == (5, len(term.collision.pairs))


def test_a_config_srdf_is_relative_to_the_config_and_follows_its_urdf(tmp_path):
    srdf(tmp_path, ("link2", "link6"), name="arm.srdf")
    config = tmp_path / "c.toml"
    config.write_text('[robot]\nsrdf = "arm.srdf"\n')
    settings = load_settings(config)
    assert settings.srdf == str(tmp_path / "arm.srdf")
    model = build_collision_model(robot_from_settings(settings))
    assert frozenset(("link2", "link6")) not in names(model)
    assert load_settings(config, robot="panda").srdf is None  # another robot: not its SRDF
    assert load_settings(robot="ur5").srdf == str(shipped_srdf("ur5"))
    text = companion_config_text("ur5", "ur5_on_satellite.urdf")
    assert f'srdf = "{shipped_srdf("ur5")}"' in text


@pytest.mark.slow  # a plan (of given coefficients)
def test_a_plan_reports_only_checked_pairs(tmp_path):
    robot = load_robot(PAPER_URDF)
    every = names(build_collision_model(robot))
    # leave one pair: the check, the proxy and result.json's collision pair are that pair
    keep = frozenset(("base", "link4"))
    path = srdf(tmp_path, *[tuple(p) for p in every - {keep}])
    config = tmp_path / "c.toml"
    config.write_text(f'[robot]\nsrdf = "{path.name}"\n')
    out = tmp_path / "out"
    assert main(["--config", str(config), "--coefficients", *["0"] * 12, "--out", str(out),
                 "--quiet"]) in (0, 3)
    doc = json.loads((out / "result.json").read_text())
    assert frozenset(doc["collision"]["pair"]) == keep


def test_read_disabled_pairs_checks_the_file(tmp_path):
    model = load_robot(PAPER_URDF).model
    assert read_disabled_pairs(srdf(tmp_path, ("link1", "link3")), model) == (("link1", "link3"),)
    bad = tmp_path / "bad.srdf"
    bad.write_text("<robot><disable_collisions link1='link1'")
    with pytest.raises(RobotDescriptionError, match="not valid XML"):
        read_disabled_pairs(bad, model)
    with pytest.raises(RobotDescriptionError, match="'link9'.*link6"):
        read_disabled_pairs(srdf(tmp_path, ("link1", "link9")), model)
    with pytest.raises(RobotDescriptionError, match="not found"):
        read_disabled_pairs(tmp_path / "none.srdf", model)


@pytest.mark.parametrize("case", ["missing", "malformed", "unknown-link"])
def test_bad_srdf_is_one_error_line(case, tmp_path, capfd):
    path = {"missing": lambda: tmp_path / "none.srdf",
            "malformed": lambda: srdf(tmp_path, ("link1", "link3")).with_suffix(".srdf"),
            "unknown-link": lambda: srdf(tmp_path, ("link1", "forearm_link"))}[case]()
    if case == "malformed":
        path.write_text("<robot><disable_collisions")
    config = tmp_path / "c.toml"
    config.write_text(f'[robot]\nsrdf = "{path.name}"\n')
    word = {"missing": "not found", "malformed": "not valid XML",
            "unknown-link": "forearm_link"}[case]
    assert_bad_input(capfd, ["--config", str(config)], tmp_path / "out", "SRDF", word)


def test_the_replay_finds_a_composed_arms_srdf_through_its_companion(tmp_path):
    from viz.collision import plan_srdf
    urdf = mount_arm("ur5", tmp_path)
    assert plan_srdf(urdf) is None  # no companion config: nothing names an SRDF
    name, text = composed_companion(urdf.name)
    (tmp_path / name).write_text(text)
    assert plan_srdf(urdf) == str(shipped_srdf("ur5"))
    assert plan_srdf(PAPER_URDF) is None
