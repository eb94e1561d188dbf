"""Reading a ``result.json`` for export: a bounded read, then the fields the export uses checked.

A result file may come from anywhere (edited by hand, truncated, written by another tool). It is
read with :func:`planner.core.io.read_bytes` (a regular file of at most 256 MiB), parsed as
strict JSON (``NaN`` and ``Infinity`` are not JSON; nesting too deep for the parser and integers
of thousands of digits are refused) and checked by :func:`check_result` against what the export
reads: the types, sizes and ranges of the fields of the JSON Schema of result.json
(:mod:`planner.results.json_schema`) that :mod:`planner.export.formats` uses. Each problem is one
:class:`ExportError` naming the field (``segments[1].duration``), before any work is done.

The check is written here rather than by ``jsonschema`` (a test dependency only): the export
needs ranges the schema does not state (finite numbers, durations inside
:data:`planner.core.ranges.DURATION_RANGE`, equal vector lengths), and one message per field.
"""

from __future__ import annotations

import json
import math

from planner.core.errors import PlannerError
from planner.core.io import read_bytes
from planner.core.ranges import (
    DURATION_RANGE,
    MAX_JOINT_LIMIT,
    MAX_NORMALIZED_COEFFICIENT,
    MAX_POSITION,
)
from planner.results.schema import unreadable_version

#: Motion start times and total durations [s]: the plan's own range, for a plan of segments.
TIME_RANGE = (0.0, DURATION_RANGE[1])
#: Magnitude of a component of ``momentum`` read [kg m/s, kg m^2/s]: a 1e6 kg station at the
#: 10 m/s of planner.core.ranges is 1e7; anything finite below this rolls out in float range.
MAX_MOMENTUM = 1e12


#: The top-level fields of result.json the export reads (``segments`` entries: SEGMENT_FIELDS).
FIELDS = ("joint_names", "joint_lower", "joint_upper", "robot", "ee_frame", "base_initial",
          "rollout", "trajectory_family", "segments")
#: The fields of one ``segments`` entry the export reads.
SEGMENT_FIELDS = ("joint_initial", "joint_final", "duration", "start_time",
                  "coefficients_normalized", "kind", "retiming", "trajectory_family")


class ExportError(PlannerError):
    """A result file cannot be exported (missing fields, bad rate, ...)."""


def _reject_constant(name):
    raise ExportError(f"it holds {name}, which is not JSON (a number must be finite)")


def read_result(path) -> dict:
    """Read and check a ``result.json`` (:func:`check_result`); errors name the file and field."""
    data = read_bytes(path, "result file", ExportError)
    try:
        doc = json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except ExportError as exc:
        raise ExportError(f"result file {path} is not valid JSON: {exc}") from None
    except RecursionError:
        raise ExportError(f"result file {path} is not valid JSON: nested too deep") from None
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError, an integer too long
        raise ExportError(f"result file {path} is not valid JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise ExportError(f"result file {path} is not a JSON object")
    unreadable = unreadable_version(doc)
    if unreadable is not None:
        raise ExportError(f"result file {path}: {unreadable}")
    try:
        check_result(doc)
    except ExportError as exc:
        raise ExportError(f"result file {path}: {exc}") from None
    return doc


def _missing(name: str) -> ExportError:
    parent, dot, key = name.rpartition(".")
    if dot:
        return ExportError(f"'{parent}' has no '{key}' field")
    return ExportError(f"has no '{name}' field (is it a planner result.json?)")


def _get(obj: dict, key: str, name: str, required: bool = True):
    if key not in obj:
        if required:
            raise _missing(name)
        return None
    return obj[key]


def _number(value, name: str, bounds=(-math.inf, math.inf)) -> float:
    """``value`` as a finite float inside ``bounds`` (a bool, string or 400-digit int: refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ExportError(f"'{name}' must be a number, got {type(value).__name__}")
    try:
        number = float(value)
    except OverflowError:
        raise ExportError(f"'{name}' is a number too large ({len(str(abs(value)))} digits)") \
            from None
    if not math.isfinite(number) or not bounds[0] <= number <= bounds[1]:
        raise ExportError(f"'{name}' must be a finite number in [{bounds[0]:g}, {bounds[1]:g}], "
                          f"got {number:g}")
    return number


def _vector(value, name: str, size: int | None = None, bound: float = math.inf) -> list:
    """``value`` as a list of finite floats of magnitude at most ``bound`` (and ``size`` long)."""
    if not isinstance(value, list):
        raise ExportError(f"'{name}' must be a list of numbers, got {type(value).__name__}")
    if size is not None and len(value) != size:
        raise ExportError(f"'{name}' must have {size} numbers, got {len(value)}")
    return [_number(v, f"{name}[{i}]", (-bound, bound)) for i, v in enumerate(value)]


def _object(value, name: str) -> dict:
    if not isinstance(value, dict):
        raise ExportError(f"'{name}' must be an object, got {type(value).__name__}")
    return value


def _string(value, name: str) -> str:
    if not isinstance(value, str) or not value:
        raise ExportError(f"'{name}' must be a non-empty string, got {type(value).__name__}")
    return value


def check_result(doc: dict) -> None:
    """Check the fields of a result document the export reads; raise :class:`ExportError`.

    ``joint_names`` (n strings), ``joint_lower`` and ``joint_upper`` (n numbers each),
    ``robot`` and ``ee_frame`` (strings), ``base_initial`` (``position`` of 3 numbers,
    ``quaternion_wxyz`` a unit quaternion), ``rollout.order`` (4 or 6), ``trajectory_family``
    (an object with a string ``kind``), and each entry of ``segments`` (or, without them, the
    top-level fields of the same names): ``joint_initial`` and ``joint_final`` (n numbers),
    ``duration`` in :data:`~planner.core.ranges.DURATION_RANGE`, ``start_time``,
    ``coefficients_normalized`` (finite numbers; their count is the family's to check),
    ``kind`` and ``retiming`` (``s`` and ``sdot``, equally long). Segments follow one another
    and end within :data:`TIME_RANGE`. ``momentum`` (``linear``, ``angular``: 3 finite numbers
    each, within :data:`MAX_MOMENTUM`) if given; documents before schema 1.3 have none (zero).
    """
    names = _get(doc, "joint_names", "joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(v, str) for v in names):
        raise ExportError("'joint_names' must be a non-empty list of strings")
    n = len(names)
    for key in ("joint_lower", "joint_upper"):
        value = _get(doc, key, key)
        if isinstance(value, list) and len(value) != n:  # the CSV header would not fit the rows
            raise ExportError(f"'joint_names' has {n} names but '{key}' {len(value)} numbers")
        _vector(value, key, n, MAX_JOINT_LIMIT)
    _string(_get(doc, "robot", "robot"), "robot")
    if "ee_frame" in doc:
        _string(doc["ee_frame"], "ee_frame")
    base = _object(_get(doc, "base_initial", "base_initial"), "base_initial")
    _vector(_get(base, "position", "base_initial.position"), "base_initial.position", 3,
            MAX_POSITION)
    quaternion = _vector(_get(base, "quaternion_wxyz", "base_initial.quaternion_wxyz"),
                         "base_initial.quaternion_wxyz", 4, 2.0)
    if abs(math.fsum(q * q for q in quaternion) - 1.0) > 1e-6:
        raise ExportError("'base_initial.quaternion_wxyz' must be a unit quaternion")
    if doc.get("momentum") is not None:
        momentum = _object(doc["momentum"], "momentum")
        for key in ("linear", "angular"):
            _vector(_get(momentum, key, f"momentum.{key}"), f"momentum.{key}", 3, MAX_MOMENTUM)
    if "rollout" in doc:
        order = _get(_object(doc["rollout"], "rollout"), "order", "rollout.order", False)
        if order is not None and (isinstance(order, bool) or order not in (4, 6)):
            raise ExportError(f"'rollout.order' must be 4 or 6, got {order!r}")
    family = doc.get("trajectory_family")
    if family is not None:
        _string(_get(_object(family, "trajectory_family"), "kind", "trajectory_family.kind",
                     False) or "paper", "trajectory_family.kind")
    segments = doc.get("segments")
    if segments is None:
        _segment(dict(doc, start_time=doc.get("start_time", 0.0)), "", n)
        return
    if not isinstance(segments, list) or not segments:
        raise ExportError("'segments' must be a non-empty list of objects")
    end = 0.0
    for i, seg in enumerate(segments):
        start, duration = _segment(_object(seg, f"segments[{i}]"), f"segments[{i}].", n)
        if i and abs(start - end) > 1e-6 * max(1.0, end):
            raise ExportError(f"'segments[{i}].start_time' is {start:g} s, but segment {i - 1} "
                              f"ends at {end:g} s")
        end = start + duration
        if end > TIME_RANGE[1]:
            raise ExportError(f"the segments end at {end:g} s, past {TIME_RANGE[1]:g} s")


def _segment(seg: dict, prefix: str, n: int) -> tuple:
    """Check one motion segment; return its ``(start_time, duration)`` [s]."""
    for key in ("joint_initial", "joint_final"):
        _vector(_get(seg, key, prefix + key), prefix + key, n, MAX_JOINT_LIMIT)
    duration = _number(_get(seg, "duration", prefix + "duration"), prefix + "duration",
                       DURATION_RANGE)
    start = _number(seg.get("start_time", 0.0), prefix + "start_time", TIME_RANGE)
    _vector(_get(seg, "coefficients_normalized", prefix + "coefficients_normalized"),
            prefix + "coefficients_normalized", bound=MAX_NORMALIZED_COEFFICIENT)
    if "kind" in seg:
        _string(seg["kind"], prefix + "kind")
    law = seg.get("retiming")
    if law is not None:
        law = _object(law, prefix + "retiming")
        s = _vector(_get(law, "s", prefix + "retiming.s"), prefix + "retiming.s")
        _vector(_get(law, "sdot", prefix + "retiming.sdot"), prefix + "retiming.sdot", len(s))
    return start, duration
