"""Plug-ins from outside the package: a toy term, family and optimizer, each planned with.

The toy family and optimizer (tests/plugins.py) are registered by conftest.py; nothing in
``planner`` names them. Each test would fail if a seam were closed again: a registry that a
config, the problem, the report or the export does not consult.
"""

import json

import numpy as np
import plugins
import pytest

import planner
from planner.config.files import PAPER_CONFIG
from planner.core.errors import PlannerError
from planner.export.formats import resample
from planner.problem.objective import TERMS


def config(tmp_path, text):
    path = tmp_path / "plugin.toml"
    path.write_text(text)
    return path


def test_a_toy_term_joins_F_by_its_config_key(tmp_path):
    plain = planner.load_problem(PAPER_CONFIG, reach="paper")
    x = np.zeros((1, plain.dimension))
    with plugins.register_toy_term() as term:
        problem = planner.load_problem(config(tmp_path, "[objective]\nK_travel = 0.5\n"),
                                       reach="paper")
        ev = problem.evaluate(x)
        travel = np.abs(problem.trajectory.theta_final - problem.task.joint_initial).sum()
        assert problem.weights["travel"] == 0.5 and term.name in ev.terms
        np.testing.assert_allclose(ev.terms["travel"], travel)
        np.testing.assert_allclose(ev.fitness, plain.evaluate(x).fitness + travel / 0.5)
        plan = planner.solve_problem(problem, generations=1, workers=1)
        doc = json.loads(plan.write(tmp_path / "out").read_text())
        assert doc["weights"]["travel"] == 0.5 and doc["term_units"]["travel"] == "rad"
        assert doc["terms"]["travel"] == pytest.approx(travel, rel=1e-12)
    assert "travel" not in TERMS


def test_a_toy_family_plans_and_exports_by_its_kind(tmp_path):
    problem = planner.load_problem(
        config(tmp_path, '[trajectory]\nkind = "bump"\nheight = 0.25\n'))
    family = problem.trajectory
    assert isinstance(family, plugins.BumpFamily) and family.height == 0.25
    assert problem.shape_dimension == 6
    plan = planner.solve_problem(problem, generations=1, workers=1, refine=False)
    doc = json.loads(plan.write(tmp_path / "out").read_text())
    assert doc["trajectory_family"] == {"kind": "bump", "height": 0.25}
    # the saved motion is the family's: the samples equal a re-evaluation at their times
    t = np.asarray(doc["trajectory"]["t"])
    theta, = family.evaluate(plan.x[:6], t, derivatives=0,
                             theta_final=np.asarray(doc["joint_final"])[None])
    np.testing.assert_allclose(doc["trajectory"]["joints"], theta[0], atol=1e-12)
    # the export rebuilds the family from result.json by its kind
    samples = resample(doc, 50.0, problem.robot)
    np.testing.assert_allclose(samples.positions[-1], doc["trajectory"]["joints"][-1],
                               atol=1e-12)
    np.testing.assert_allclose(samples.base_position[-1], doc["base_final"]["position"],
                               atol=1e-6)


def test_a_toy_family_option_of_another_kind_is_an_error(tmp_path):
    with pytest.raises(PlannerError, match="height is not an option of kind 'paper'"):
        planner.load_problem(config(tmp_path, "[trajectory]\nheight = 0.25\n"))
    with pytest.raises(PlannerError, match="unknown trajectory kind 'spline'"):
        planner.load_problem(config(tmp_path, '[trajectory]\nkind = "spline"\n'))


def test_a_toy_optimizer_plans_by_its_name(tmp_path):
    problem = planner.load_problem(config(tmp_path, '[optimizer]\nname = "random"\n'),
                                   reach="paper")
    plan = planner.solve_problem(problem, generations=3, workers=1, polish_evaluations=0)
    assert plan.optimizer == "random"
    assert plan.optimization.evaluations == 4 * 16 and plan.optimization.swarm_names == (
        "random",)
    # what random search found is the best of its draws, re-evaluated by the problem
    assert plan.optimization.fun == pytest.approx(problem.objective(plan.x[None])[0], rel=1e-12)


def test_a_plug_in_cannot_replace_a_built_in_term_in_silence():
    import dataclasses

    from planner.problem.objective import register_term

    built_in = TERMS["attitude"]
    names = list(TERMS)
    impostor = dataclasses.replace(built_in, function=lambda ctx: 0 * ctx.reach_miss)
    with pytest.raises(ValueError, match="'attitude' is already registered.*replace=True"):
        register_term(impostor)
    assert TERMS["attitude"] is built_in
    with pytest.raises(ValueError, match="config key 'K_q'"):
        register_term(dataclasses.replace(built_in, name="attitude2"))
    assert list(TERMS) == names
    assert register_term(built_in) is built_in  # the same term again: a module imported twice
    try:
        assert register_term(impostor, replace=True) is impostor
        assert list(TERMS) == names  # replaced in its place in F's sum
    finally:
        register_term(built_in, replace=True)
    assert TERMS["attitude"] is built_in
