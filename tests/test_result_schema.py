"""result.json's version, its JSON Schema, and real results validated against the shipped file."""

from __future__ import annotations

import hashlib
import json

import jsonschema
import numpy as np
import pytest

import planner
from planner.config.files import PAPER_CONFIG
from planner.results import json_schema as js
from planner.results.schema import RESULT_FIELDS, SCHEMA_VERSION
from planner.solve.plan import evaluate_coefficients

#: A digest of the fields (and keys of object fields) of each schema version: adding a field
#: without growing SCHEMA_VERSION's MINOR fails test_a_new_field_grows_the_schema_version.
#: 1.1 added retiming and segments[k].retiming; 1.2 added collision_checked; 1.3 added
#: momentum, ee_target_orientation_wxyz, ee_orientation_error_deg, ik_branches,
#: peak_attitude_deg, clearance_kept, environment, branches and approach (with
#: segments[k].trajectory_family).
PINNED = {"1.0": "5abd5672344d454d1cd5c7b5182fecb8f6da8753cfef91e7f710c99ec43b3b73",
          "1.1": "48e4f1c9ce57f622c60cfb8f5d7a031579fccc238682128500ce4f91d93355ed",
          "1.2": "16a611d81f00a89573dcc165d2df00137c59b6006c34cf69f0d88698f614549b",
          "1.3": "7f1179c963f8a91f03db307721e04b1f1e50c776a5b9cd01f82d0452f66ed341"}


def layout() -> str:
    """The names a schema version fixes: every field and the listed keys of object fields."""
    keys = {}
    for name in RESULT_FIELDS:
        schema = js.FIELD_TYPES[name]
        schema = schema.get("anyOf", [schema])[0]
        keys[name] = sorted(schema.get("properties", {}))
    return hashlib.sha256(json.dumps(keys).encode()).hexdigest()


def validate(document: dict) -> None:
    jsonschema.validate(document, js.shipped_schema(), cls=jsonschema.Draft202012Validator)


def test_the_shipped_schema_is_the_one_built_from_the_field_list():
    shipped = js.shipped_schema()
    jsonschema.Draft202012Validator.check_schema(shipped)
    assert shipped == js.json_schema(), ("planner/results/result.schema.json is stale: python -m "
                                         "planner.results.json_schema > "
                                         "planner/results/result.schema.json")
    assert list(shipped["properties"]) == list(RESULT_FIELDS)
    assert set(js.FIELD_TYPES) == set(RESULT_FIELDS)
    assert shipped["properties"]["schema_version"]["pattern"]
    assert SCHEMA_VERSION in shipped["$id"]


def test_a_field_without_a_type_fails_the_build(monkeypatch):
    monkeypatch.setattr(js, "RESULT_FIELDS", (*RESULT_FIELDS, "new_field"))
    with pytest.raises(KeyError, match="new_field"):
        js.json_schema()


def test_a_new_field_grows_the_schema_version():
    assert PINNED.get(SCHEMA_VERSION) == layout(), (
        "the fields of result.json changed: grow planner.results.schema.SCHEMA_VERSION (MINOR "
        f"for an added field) and pin {SCHEMA_VERSION!r}'s new digest {layout()} here")


def test_the_schema_rejects_what_is_not_a_result(tmp_path):
    plan = evaluate_coefficients(planner.load_problem(PAPER_CONFIG), np.zeros(12))
    doc = json.loads(planner.write_plan(plan, tmp_path / "out").read_text())
    validate(doc)
    for broken in ({k: v for k, v in doc.items() if k != "fitness"},  # a field missing
                   {**doc, "schema_version": 1},                       # not "MAJOR.MINOR"
                   {**doc, "ee_target": [0.0, 1.0]},                   # not a 3-vector
                   {**doc, "reach": "somewhere"},
                   {**doc, "base_final": {"position": [0, 0, 0]}}):    # no quaternion
        with pytest.raises(jsonschema.ValidationError):
            validate(broken)


def test_a_result_records_its_version_and_schema(tmp_path):
    plan = evaluate_coefficients(planner.load_problem(PAPER_CONFIG), np.zeros(12))
    doc = json.loads(planner.write_plan(plan, tmp_path / "out").read_text())
    assert doc["schema_version"] == SCHEMA_VERSION
    assert doc["ffplanner"] == planner.__version__
    assert list(doc)[:2] == ["schema_version", "ffplanner"]


def test_a_ur5_result_matches_the_schema(tmp_path):
    problem = planner.load_problem(robot="ur5")
    plan = evaluate_coefficients(problem, np.zeros(problem.shape_dimension))
    validate(json.loads(planner.write_plan(plan, tmp_path / "out").read_text()))


@pytest.mark.slow
def test_a_planned_ur5_result_matches_the_schema(tmp_path):
    plan = planner.solve_problem(planner.load_problem(robot="ur5"), seed=0, workers=1,
                                 generations=1)
    validate(json.loads(plan.write(tmp_path / "out").read_text()))


@pytest.mark.slow
def test_a_sweep_points_result_matches_the_schema():
    from planner.cli.sweep import point_result
    from planner.config.files import load_settings
    from planner.sweep.grid import parse_grid, point_seed

    grid = parse_grid("box:0.6,0.7,1.1,1.2,0.17,0.17:2")
    target = grid.targets[1]
    result = point_result(load_settings(PAPER_CONFIG), target, point_seed(0, target), 1)
    document = json.loads(json.dumps(result.document))
    validate(document)
    assert document["ee_target"] == pytest.approx(list(target))


def test_the_readers_refuse_a_newer_major_and_read_a_newer_minor(tmp_path, capsys):
    from planner.export.formats import main as export
    from viz.result import ResultFileError, load_result

    plan = evaluate_coefficients(planner.load_problem(PAPER_CONFIG), np.zeros(12))
    doc = json.loads(planner.write_plan(plan, tmp_path / "out").read_text())
    major = int(SCHEMA_VERSION.split(".")[0])
    for version, readable in ((f"{major}.99", True), (f"{major + 1}.0", False)):
        path = tmp_path / f"{version}.json"
        path.write_text(json.dumps({**doc, "schema_version": version, "a_new_field": 1}))
        out = tmp_path / f"{version}.csv"
        code = export([str(path), "--format", "csv", "--out", str(out)])
        err = capsys.readouterr().err
        assert (code, out.exists()) == ((0, True) if readable else (2, False)), err
        if readable:
            assert load_result(path)["schema_version"] == version
        else:
            assert f"schema_version {version} is newer" in err
            with pytest.raises(ResultFileError, match="upgrade ffplanner"):
                load_result(path)
    old = tmp_path / "old.json"  # written before the field existed
    old.write_text(json.dumps({k: v for k, v in doc.items()
                               if k not in ("schema_version", "ffplanner")}))
    assert load_result(old)["fitness"] == doc["fitness"]
