"""`python -m planner.solve` end to end with the paper's reach (section 6): the pinned
result.json, the paper's vectors, --plots. Exact reach is tested in tests/test_reach.py."""

import json

import numpy as np
import pytest

from planner.cli.solve import main
from planner.problem.objective import quaternion_error

#: The paper's optimum (6.5), a in its units (t in seconds).
PAPER_A = [-0.1754e-5, 0.2040e-5, 0.0322e-5, 0.1530e-5, 0.2502e-5, 0.1389e-5, -0.0579e-5,
           0.0757e-5, 0.0480e-5, 0.2341e-5, -0.1018e-5, -0.0546e-5]
PINNED = ["robot", "optimizer", "seed", "duration", "joint_names", "joint_lower", "joint_upper",
          "joint_initial", "joint_final", "coefficients", "fitness", "terms", "weights",
          "base_initial", "base_final", "base_error", "ee_target", "ee_final", "evaluations",
          "wall_time_s", "history", "interrupted", "trajectory", "ee_corrected", "ee_error"]


PAPER_REACH = '[task]\nreach = "paper"\n'


def solve(tmp_path, *args, config=""):
    """Run the CLI with ``reach = "paper"`` and the config lines ``config``."""
    path = tmp_path / "paper_reach.toml"
    path.write_text(PAPER_REACH + config)
    out = tmp_path / "out"
    assert main([*args, "--config", str(path), "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "result.json").read_text()), out


@pytest.fixture(scope="module")
def paper_vector_result(tmp_path_factory):
    return solve(tmp_path_factory.mktemp("paper"), "--coefficients", *map(str, PAPER_A))[0]


def test_result_has_every_pinned_field(paper_vector_result):
    doc = paper_vector_result
    assert not [k for k in PINNED if k not in doc]
    assert set(doc["terms"]) == set(doc["weights"]) == {"attitude", "position", "rate",
                                                        "acceleration", "reach", "clearance"}
    assert doc["reach"] == "paper" and doc["reached"] is True
    assert set(doc["base_initial"]) == set(doc["base_final"]) == {"position", "quaternion_wxyz"}
    assert {"t", "joints", "base_position", "base_quaternion_wxyz", "ee_position"} <= set(
        doc["trajectory"])
    assert doc["optimizer"] is None and doc["history"] == [] and doc["interrupted"] is False


def test_result_fields_mean_what_they_say(paper_vector_result):
    doc = paper_vector_result
    np.testing.assert_allclose(doc["coefficients"], PAPER_A, rtol=1e-12)
    f = sum(doc["terms"][k] / doc["weights"][k] for k in doc["terms"])
    assert doc["fitness"] == pytest.approx(f, rel=1e-12)
    dq = quaternion_error(np.array(doc["base_initial"]["quaternion_wxyz"]),
                          np.array(doc["base_final"]["quaternion_wxyz"]))
    np.testing.assert_allclose(doc["base_error"]["quaternion"], dq, atol=1e-15)
    assert doc["terms"]["attitude"] == pytest.approx(np.linalg.norm(dq[1:]), abs=1e-15)
    dp = np.subtract(doc["base_final"]["position"], doc["base_initial"]["position"])
    np.testing.assert_allclose(doc["base_error"]["position"], dp, atol=1e-15)
    traj = doc["trajectory"]
    # paper reach: the planned motion, then the correction motion of the same duration
    assert [s["kind"] for s in doc["segments"]] == ["plan", "correction"]
    assert traj["t"][0] == 0.0 and traj["t"][-1] == pytest.approx(2 * doc["duration"])
    seg = np.array(traj["segment"])
    assert (seg == 0).sum() == 201 and (seg == 1).sum() == 200
    np.testing.assert_allclose(traj["joints"][0], doc["joint_initial"], atol=1e-12)
    np.testing.assert_allclose(traj["joints"][200], doc["joint_final"], atol=1e-12)
    np.testing.assert_allclose(traj["joints"][-1], doc["correction"]["joints"], atol=1e-12)
    np.testing.assert_allclose(traj["base_position"][0], doc["base_initial"]["position"])
    np.testing.assert_allclose(traj["base_position"][-1], doc["base_final"]["position"],
                               atol=1e-9)
    np.testing.assert_allclose(traj["ee_position"][-1], doc["ee_final"], atol=1e-8)
    assert np.ptp(np.array(traj["com_position"]), axis=0).max() < 1e-9
    assert np.linalg.norm(doc["ee_error"]) < 1e-8
    np.testing.assert_allclose(doc["ee_error"], np.subtract(doc["ee_final"], doc["ee_target"]))
    # the first motion alone misses (its base moved): that is what the correction fixes
    assert np.linalg.norm(doc["ee_final_error"]) > 0.01
    assert doc["first_motion"]["ee_miss"] == pytest.approx(np.linalg.norm(doc["ee_final_error"]))


def test_paper_vectors_on_our_model(tmp_path, paper_vector_result):
    """Known answers on our model (docs/paper-notes.md): the zero vector and (6.5).

    The first motion's F is the paper's F(a); the correction motion disturbs the base further,
    so F at the end of everything is larger (and so are both base errors)."""
    zero, _ = solve(tmp_path, "--coefficients", *["0"] * 12)
    assert zero["first_motion"]["fitness"] == pytest.approx(16.505, abs=1e-3)
    assert paper_vector_result["first_motion"]["fitness"] == pytest.approx(15.067, abs=1e-3)
    for doc in (zero, paper_vector_result):
        first = doc["first_motion"]
        assert doc["terms"]["rate"] == doc["terms"]["acceleration"] == 0.0
        assert doc["fitness"] > first["fitness"]
        assert doc["base_error"]["attitude_deg"] > first["attitude_deg"]


@pytest.mark.slow
def test_short_search_writes_history_and_figures(tmp_path):
    doc, out = solve(tmp_path, "--generations", "2", "--workers", "1", "--plots")
    assert doc["optimizer"] == "mspso" and doc["seed"] == 0
    assert doc["swarm_names"] == ["elite", "child1", "child2", "child3", "child4", "child5"]
    history = np.array(doc["history"])
    assert history.shape == (3, 6)
    assert np.all(np.diff(history, axis=0) <= 0)          # best-so-far never gets worse
    # the polish starts from the swarms' best and, on this one-basin landscape, reaches the
    # optimum the full search finds (13.679) from 13.96 after 2 generations
    polish = doc["polish"]
    # (the history is the swarm's ranking F, the polish re-scores its best on the accurate one)
    assert polish["start_fitness"] == pytest.approx(history[-1].min(), rel=1e-5)
    assert polish["start_fitness"] != history[-1].min()
    first = doc["first_motion"]["fitness"]  # the optimizer's F: the first motion's
    # (the polish's on the search's rollout, the first motion's on the converged one)
    assert first == pytest.approx(polish["fitness"], rel=0, abs=2e-6)
    assert first < 13.68 < history[-1].min()
    assert doc["evaluations"] == 200 + 2 * 240 + polish["evaluations"]
    assert 0 < polish["evaluations"] <= 2000 and polish["status"] == "converged"
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert len(figures) >= 7


def test_min_base_offset_target(tmp_path, paper_vector_result):
    """[task] target_ik = "min_base_offset": another theta_d on the same target, with the
    smaller unavoidable base offset, and a lower F for the same (zero) coefficients."""
    doc, _ = solve(tmp_path, "--coefficients", *["0"] * 12,
                   config='target_ik = "min_base_offset"\n')
    assert doc["target_ik"] == "min_base_offset" and paper_vector_result["target_ik"] == "nearest"
    assert doc["base_offset"] == pytest.approx(0.02158, abs=1e-5)
    assert paper_vector_result["base_offset"] == pytest.approx(0.03885, abs=1e-5)
    assert doc["ik_residual"] < 1e-9 and np.linalg.norm(doc["ee_error"]) < 1e-8
    np.testing.assert_allclose(doc["ee_target"], paper_vector_result["ee_target"], atol=1e-12)
    # the zero vector on the nearest theta_d: 16.505
    assert doc["first_motion"]["fitness"] < 16.505 - 3.0


def test_no_polish_runs_the_swarm_alone(tmp_path):
    for args, config in ((["--no-polish"], ""), ([], "[optimizer]\npolish_evaluations = 0\n")):
        doc, _ = solve(tmp_path, "--generations", "2", "--workers", "1", *args, config=config)
        assert doc["polish"] is None
        assert doc["evaluations"] == 200 + 2 * 240
        # the first motion's F on the accurate rollout; the history is the swarm's ranking F
        assert doc["first_motion"]["fitness"] == pytest.approx(np.min(doc["history"][-1]),
                                                               rel=1e-5)


def test_target_joints_config(tmp_path):
    """A config with target_joints replaces the default target position; the end effector is
    still corrected towards where theta_d puts it with the base at its initial pose."""
    doc, _ = solve(tmp_path, "--coefficients", *["0"] * 12,
                   config="target_joints = [0.3, -0.2, 0.1, 0.4, -0.3, 0.2]\n")
    np.testing.assert_allclose(doc["joint_final"], [0.3, -0.2, 0.1, 0.4, -0.3, 0.2])
    assert doc["ik_residual"] is None
    np.testing.assert_allclose(doc["trajectory"]["ee_position"][-1], doc["ee_final"], atol=1e-8)
    assert np.linalg.norm(doc["ee_error"]) < 1e-8
    assert np.linalg.norm(doc["ee_final_error"]) > 1e-3
