"""The JSON Schema of ``result.json``, built from :mod:`planner.results.schema`'s field list.

:data:`FIELD_TYPES` gives the JSON type of every field of
:data:`~planner.results.schema.RESULT_FIELDS` (and the keys of the object fields);
:func:`json_schema` joins them, in the schema's order, with
:data:`~planner.results.schema.SCHEMA_VERSION`. The package ships the result as
``planner/results/result.schema.json`` (:func:`shipped_schema`) for tools in any language;
``python -m planner.results.json_schema > planner/results/result.schema.json`` writes it again,
and tests/test_result_schema.py fails when the shipped file, this module and the field list
disagree, and validates real results against it (with ``jsonschema``, a test dependency: the
readers check the fields they need themselves, :mod:`viz.result`).

Objects allow keys they do not list (fields are added, never renamed); a non-finite number is
written as null (:func:`planner.core.io.json_text`), so the numbers of a diverged motion may be.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from planner.results.schema import RESULT_FIELDS, SCHEMA_VERSION

#: The shipped file (package data, pyproject.toml ``[tool.setuptools.package-data]``).
SHIPPED = Path(__file__).with_name("result.schema.json")
#: Fields a document may leave out (``workers``: a plan made without a run's workers).
OPTIONAL = ("workers",)

NUMBER = {"type": ["number", "null"]}  # null: a non-finite value
INTEGER = {"type": "integer"}
STRING = {"type": "string"}
BOOLEAN = {"type": "boolean"}
VECTOR = {"type": "array", "items": NUMBER}
VECTOR3 = {**VECTOR, "minItems": 3, "maxItems": 3}
QUATERNION = {**VECTOR, "minItems": 4, "maxItems": 4}
NAMES = {"type": "array", "items": STRING}


def nullable(schema: dict) -> dict:
    """``schema`` or null."""
    return {"anyOf": [schema, {"type": "null"}]}


def record(required: dict, optional: dict | None = None) -> dict:
    """An object with the ``required`` keys (and maybe ``optional`` ones, or any other)."""
    return {"type": "object", "properties": {**required, **(optional or {})},
            "required": list(required)}


def mapping(values: dict) -> dict:
    """An object whose every value is ``values`` (e.g. one number per term of F)."""
    return {"type": "object", "additionalProperties": values}


POSE = record({"position": VECTOR3, "quaternion_wxyz": QUATERNION})
TERMS = mapping(NUMBER)
SEGMENT = record({"kind": {"enum": ["plan", "correction", "approach"]}, "start_time": NUMBER,
                  "duration": NUMBER, "joint_initial": VECTOR, "joint_final": VECTOR,
                  "coefficients_normalized": VECTOR},
                 {"retiming": record({"method": STRING, "s": VECTOR, "sdot": VECTOR}),
                  "trajectory_family": record({"kind": STRING})})

#: The JSON type of every field of RESULT_FIELDS (tests/test_result_schema.py checks the keys).
FIELD_TYPES = {
    "schema_version": {"type": "string", "pattern": r"^[0-9]+\.[0-9]+$"},
    "ffplanner": STRING,
    "robot": STRING,
    "ee_frame": STRING,
    "optimizer": nullable(STRING),
    "seed": nullable(INTEGER),
    "duration": NUMBER,
    "reach": {"enum": ["exact", "paper", "joints"]},
    "reached": BOOLEAN,
    "joint_names": NAMES,
    "joint_lower": VECTOR, "joint_upper": VECTOR,
    "joint_initial": VECTOR, "joint_final": VECTOR, "joint_end": VECTOR,
    "coefficients": VECTOR, "coefficients_normalized": VECTOR,
    "trajectory_family": record({"kind": STRING}),
    "decision": VECTOR,
    "fitness": NUMBER,
    "terms": TERMS, "weights": TERMS, "term_units": mapping(STRING),
    "base_initial": POSE, "base_final": POSE, "base_desired": POSE,
    "base_error": record({"position": VECTOR3, "quaternion": QUATERNION,
                          "attitude_deg": NUMBER}),
    "base_peak": nullable(record({"attitude_deg": NUMBER, "attitude_t": NUMBER,
                                  "position": NUMBER, "position_t": NUMBER})),
    "first_motion": record({"fitness": NUMBER, "terms": TERMS, "base_final": POSE,
                            "attitude_deg": NUMBER, "position_error": NUMBER,
                            "ee_final": VECTOR3, "ee_miss": NUMBER}),
    "ik_residual": NUMBER,
    "target_ik": nullable(STRING),
    "base_offset": NUMBER,
    "momentum": record({"linear": VECTOR3, "angular": VECTOR3}),
    "rate_limit": VECTOR, "acceleration_limit": VECTOR,
    "limits": record({"rate_peak": VECTOR, "rate_peak_t": VECTOR, "acceleration_peak": VECTOR,
                      "acceleration_peak_t": VECTOR, "rate_bound": VECTOR,
                      "acceleration_bound": VECTOR, "samples": INTEGER, "within": BOOLEAN,
                      "proved": BOOLEAN}),
    "clearance": NUMBER,
    "collision": nullable(record({"min_distance": NUMBER, "pair": NAMES, "t": NUMBER,
                                  "clearance": NUMBER, "samples": INTEGER})),
    "collision_free": nullable(BOOLEAN),
    "collision_checked": BOOLEAN,
    "clearance_kept": nullable(BOOLEAN),
    "environment": {"type": "array", "items": record(
        {"name": STRING, "position": VECTOR3, "quaternion_wxyz": QUATERNION,
         "objects": {"type": "array", "items": record(
             {"name": STRING, "position": VECTOR3, "quaternion_wxyz": QUATERNION})}},
        {"urdf": STRING})},
    "search_bound": NUMBER,
    "attitude_tolerance_deg": NUMBER,
    "peak_attitude_deg": NUMBER,
    "minimum_time": BOOLEAN,
    "retiming": nullable(record({"method": STRING, "duration": NUMBER, "uniform_duration": NUMBER,
                                 "nominal_duration": NUMBER, "intervals": INTEGER})),
    "rollout": record({"steps": INTEGER, "order": INTEGER, "nodes": INTEGER}),
    "evaluations": INTEGER, "generations": INTEGER, "status": STRING,
    "wall_time_s": NUMBER, "workers": INTEGER,
    "history": {"type": "array", "items": VECTOR},
    "swarm_names": NAMES,
    "polish": nullable(record({"start_fitness": NUMBER, "fitness": NUMBER,
                               "evaluations": INTEGER, "iterations": INTEGER,
                               "status": STRING, "message": STRING})),
    "refine": nullable(record({"start_fitness": NUMBER, "fitness": NUMBER,
                               "evaluations": INTEGER, "start": STRING})),
    "branches": nullable(record({"classes": INTEGER, "started": INTEGER,
                                 "kept": {"type": "array", "items": INTEGER},
                                 "improved": BOOLEAN})),
    "interrupted": BOOLEAN,
    "ee_target": VECTOR3, "ee_final": VECTOR3, "ee_final_error": VECTOR3,
    "ee_corrected": nullable(VECTOR3), "ee_error": VECTOR3, "ee_miss": NUMBER,
    "ee_target_orientation_wxyz": nullable(QUATERNION),
    "ee_orientation_error_deg": nullable(NUMBER),
    "ik_branches": nullable(record({"initial_base": nullable(INTEGER),
                                    "final_base": nullable(INTEGER), "kept": nullable(INTEGER),
                                    "redundancy": INTEGER})),
    "correction": nullable({"type": "object"}),
    "approach": nullable(record({}, {
        "distance": NUMBER, "start_time": NUMBER, "duration": NUMBER,
        "checked_instants": INTEGER, "max_axis_deviation": NUMBER,
        "max_orientation_deviation_deg": NUMBER, "start_miss": NUMBER, "axis": VECTOR3,
        "pregrasp_position": VECTOR3, "iterations": INTEGER, "failed": STRING})),
    "segments": {"type": "array", "items": SEGMENT, "minItems": 1},
    "warnings": NAMES,
    "config_files": NAMES,
    "trajectory": record({name: VECTOR for name in ("t", "segment")}
                         | {name: {"type": "array", "items": VECTOR} for name in (
                             "joints", "joint_rates", "joint_accelerations", "base_position",
                             "base_quaternion_wxyz", "ee_position", "com_position")}),
}


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a ``result.json`` of :data:`SCHEMA_VERSION`."""
    missing = [name for name in RESULT_FIELDS if name not in FIELD_TYPES]
    extra = [name for name in FIELD_TYPES if name not in RESULT_FIELDS]
    if missing or extra:
        raise KeyError(f"planner.results.json_schema.FIELD_TYPES lacks {missing} and has "
                       f"{extra} beyond planner.results.schema.RESULT_FIELDS")
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"ffplanner/result.schema.json/{SCHEMA_VERSION}",
        "title": "ffplanner result.json",
        "description": f"A plan of ffplanner, schema_version {SCHEMA_VERSION} (MAJOR.MINOR: "
                       "MINOR grows when fields are added). The fields' meanings: the package's "
                       "docs/results.md.",
        "type": "object",
        "properties": {name: FIELD_TYPES[name] for name in RESULT_FIELDS},
        "required": [name for name in RESULT_FIELDS if name not in OPTIONAL],
    }


def schema_text() -> str:
    """:func:`json_schema` as the text of the shipped file."""
    return json.dumps(json_schema(), indent=2) + "\n"


def shipped_schema() -> dict:
    """The shipped ``result.schema.json`` (what another tool validates a result against)."""
    return json.loads(SHIPPED.read_text())


if __name__ == "__main__":
    sys.stdout.write(schema_text())
