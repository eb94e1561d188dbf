"""The ``result.json`` schema: every top-level field, and the fields each reader needs.

One list shared by the writer (:func:`planner.results.document.result_document` writes exactly
these, in this order), the replay and the figures (:data:`REPLAY_FIELDS`, :data:`FIGURE_FIELDS`,
checked by ``viz.result``) and the field table of docs/results.md (tests/test_readme.py checks
that it lists exactly :data:`RESULT_FIELDS`; the table says what each means). Fields are an
interface other tools read: add freely, never rename one.
"""

from __future__ import annotations

#: The version of the document's layout, ``"MAJOR.MINOR"`` (the ``schema_version`` field): MINOR
#: grows when a field, or a key of an object field, is added; MAJOR when one is removed, renamed or
#: changes meaning, which this interface never does (a reader of 1.x reads every 1.y). Documents
#: written before the field existed have none; read them as ``"1.0"`` without these two fields.
#: tests/test_result_schema.py pins the fields of each version: adding one fails it until this
#: grows.
SCHEMA_VERSION = "1.3"

#: Every top-level field of result.json, grouped as docs/results.md lists them.
RESULT_FIELDS = (
    # what wrote it
    "schema_version", "ffplanner",
    # what was planned
    "robot", "ee_frame", "optimizer", "seed", "duration", "reach", "reached",
    # the joints and the path
    "joint_names", "joint_lower", "joint_upper", "joint_initial", "joint_final", "joint_end",
    "coefficients", "coefficients_normalized", "trajectory_family", "decision",
    # the objective
    "fitness", "terms", "weights", "term_units",
    # the base
    "base_initial", "base_final", "base_desired", "base_error", "base_peak", "first_motion",
    "ik_residual", "target_ik", "base_offset", "momentum",
    # limits and clearance
    "rate_limit", "acceleration_limit", "limits", "clearance", "collision", "collision_free",
    "collision_checked", "clearance_kept", "environment",
    # the search
    "search_bound", "attitude_tolerance_deg", "peak_attitude_deg", "minimum_time", "retiming",
    "rollout", "evaluations", "generations", "status", "wall_time_s", "workers",
    "history", "swarm_names", "polish", "refine", "branches", "interrupted",
    # the end effector
    "ee_target", "ee_final", "ee_final_error", "ee_corrected", "ee_error", "ee_miss",
    "ee_target_orientation_wxyz", "ee_orientation_error_deg", "ik_branches", "correction",
    "approach",
    # the motion
    "segments", "warnings", "config_files", "trajectory",
)

#: Fields the replay needs (``trajectory.x`` is the field ``x`` of the ``trajectory`` object).
REPLAY_FIELDS = (
    "robot", "joint_names", "ee_target",
    "trajectory.t", "trajectory.joints", "trajectory.base_position",
    "trajectory.base_quaternion_wxyz", "trajectory.ee_position",
)

#: Fields the figures need (``history`` may be an empty list).
FIGURE_FIELDS = (
    "joint_names", "ee_target", "history", "rate_limit", "acceleration_limit",
    "trajectory.t", "trajectory.joints", "trajectory.joint_rates",
    "trajectory.joint_accelerations", "trajectory.base_position",
    "trajectory.base_quaternion_wxyz", "trajectory.ee_position",
)


def ordered(document: dict) -> dict:
    """``document`` with its fields in :data:`RESULT_FIELDS` order; a field not in it is an error.

    The writer calls this, so a field added to the document but not to the schema (and so not
    to docs/results.md) fails every run's tests.
    """
    unknown = sorted(set(document) - set(RESULT_FIELDS))
    if unknown:
        raise KeyError(f"result.json field(s) {unknown} are not in "
                       "planner.results.schema.RESULT_FIELDS")
    return {name: document[name] for name in RESULT_FIELDS if name in document}


def unreadable_version(document: dict) -> str | None:
    """Why this ffplanner cannot read ``document``: a MAJOR newer than its own; else None.

    The readers (``planner.export``, ``viz.replay``, ``viz.figures``) refuse such a file with
    this message; a newer MINOR only adds fields, which they ignore. A document without
    ``schema_version`` was written before the field existed (1.0 without it).
    """
    version = document.get("schema_version", SCHEMA_VERSION)
    major, dot, minor = str(version).partition(".")
    if not (isinstance(version, str) and dot and major.isdigit() and minor.isdigit()):
        return f"schema_version {version!r} is not \"MAJOR.MINOR\""
    if int(major) > int(SCHEMA_VERSION.split(".")[0]):
        return (f"schema_version {version} is newer than this ffplanner reads ({SCHEMA_VERSION}):"
                " upgrade ffplanner")
    return None
