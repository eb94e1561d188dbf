"""Reading ``result.json`` (written by ``python -m planner.solve``) for the replay and the figures.

The checks here turn a missing file, invalid JSON, a missing field or a trajectory of the wrong
shape into one :class:`ResultFileError` whose message names the file and the field, so that the
command lines can print it as one line and exit with code 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from planner.core.errors import PlannerError
from planner.core.io import read_bytes
from planner.core.ranges import LIMIT_RANGE
from planner.results.schema import REPLAY_FIELDS, unreadable_version

#: Longest integer literal accepted in a result file (digits): every one converts to a float.
MAX_INTEGER_DIGITS = 300

# Number of columns of each (T, k) trajectory array; None means "one per joint".
_COLUMNS = {
    "joints": None, "joint_rates": None, "joint_accelerations": None,
    "base_position": 3, "base_quaternion_wxyz": 4, "ee_position": 3, "com_position": 3,
}


class ResultFileError(PlannerError):
    """A result file is missing, is not JSON, or lacks a field the replay or figures need."""


def load_result(path, fields=REPLAY_FIELDS) -> dict:
    """Read a result file and check that it has ``fields`` with consistent shapes.

    Parameters
    ----------
    path : str or Path
        The ``result.json`` to read.
    fields : sequence of str
        Required fields; ``"trajectory.t"`` names a field of the ``trajectory`` object.

    Returns
    -------
    dict
        The parsed JSON object, unchanged.

    Raises
    ------
    ResultFileError
        If the file cannot be read or parsed, a field is missing, or the trajectory arrays do not
        have the shapes ``t (T,)``, ``joints (T, n)`` with ``n = len(joint_names)``, ...
    """
    path = Path(path)
    data = read_bytes(path, "result file", ResultFileError)
    try:
        result = json.loads(data, parse_int=_small_int(path))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ResultFileError(f"{path} is not valid JSON ({_one_line(exc)})") from None
    except RecursionError:
        raise ResultFileError(f"{path} nests arrays or objects too deeply to be a result "
                              "file") from None
    if not isinstance(result, dict):
        raise ResultFileError(f"{path} holds a JSON {type(result).__name__}, expected an object")
    check_result(result, fields, source=str(path))
    return result


def _small_int(path):
    """``parse_int`` for :func:`json.loads` refusing integers of more than a few digits."""
    def parse(text: str) -> int:
        digits = len(text.lstrip("-"))
        if digits > MAX_INTEGER_DIGITS:
            raise ResultFileError(f"{path} has an integer of {digits} digits; a result file "
                                  f"holds at most {MAX_INTEGER_DIGITS}")
        return int(text)
    return parse


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def check_result(result: dict, fields=REPLAY_FIELDS, source: str = "result") -> None:
    """Check that ``result`` has ``fields`` and that its trajectory arrays agree in shape.

    Raises
    ------
    ResultFileError
        Naming ``source`` and the first offending field.
    """
    unreadable = unreadable_version(result)
    if unreadable is not None:
        raise ResultFileError(f"{source}: {unreadable}")
    for field in fields:
        head, _, tail = field.partition(".")
        if head not in result:
            raise ResultFileError(f"{source} has no field '{head}'")
        if tail:
            if not isinstance(result[head], dict):
                raise ResultFileError(f"{source}: field '{head}' must be an object")
            if tail not in result[head]:
                raise ResultFileError(f"{source} has no field '{field}'")
    names = result.get("joint_names")
    if "joint_names" in fields and (
            not isinstance(names, list) or not names
            or not all(isinstance(n, str) for n in names)):
        raise ResultFileError(f"{source}: 'joint_names' must be a non-empty list of strings")
    for key in ("ee_target", "ee_final", "ee_corrected"):
        if key in result and (key in fields or result[key] is not None):
            _array(result[key], (3,), f"{source}: '{key}'")
    for key in ("rate_limit", "acceleration_limit"):
        if key in fields:
            value = result[key]
            low, high = LIMIT_RANGE
            values = value if isinstance(value, list) and value else [value]
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       and math.isfinite(v) and low <= v <= high for v in values):
                raise ResultFileError(
                    f"{source}: '{key}' must be a number or a list of numbers (one per joint) "
                    f"in [{low:g}, {high:g}], got {value!r}")
    if "history" in fields:
        _check_history(result, source)
    trajectory = result.get("trajectory")
    if isinstance(trajectory, dict) and "trajectory.t" in fields:
        _check_trajectory(trajectory, len(names) if names else None, source)


def trajectory_array(result: dict, name: str) -> np.ndarray:
    """Return ``result["trajectory"][name]`` as a float array."""
    return np.asarray(result["trajectory"][name], dtype=float)


def resolve_robot(result: dict, result_path) -> Path:
    """Return the URDF named by ``result["robot"]``.

    A relative path is looked up from the current folder, then from the result file's folder;
    if the recorded file is gone (an output folder copied or moved), the file of that name
    beside the result file is tried last.

    Raises
    ------
    ResultFileError
        If no such file exists.
    """
    robot = result.get("robot")
    if not isinstance(robot, str) or not robot:
        raise ResultFileError(f"{result_path}: 'robot' must be the path of a URDF")
    candidates = [Path(robot)]
    beside = Path(result_path).resolve().parent
    if not candidates[0].is_absolute():
        candidates.append(beside / robot)
    if (beside / Path(robot).name) not in candidates:
        candidates.append(beside / Path(robot).name)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise ResultFileError(f"{result_path}: robot URDF not found (tried {tried})")


def _array(value, shape, what) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ResultFileError(f"{what} must be numbers") from None
    if array.shape != shape and not (
            len(shape) == 2 and shape[1] is None and array.ndim == 2
            and array.shape[0] == shape[0]):
        want = "x".join("?" if s is None else str(s) for s in shape)
        got = "x".join(str(s) for s in array.shape) or "scalar"
        raise ResultFileError(f"{what} has shape {got}, expected {want}")
    if not np.all(np.isfinite(array)):
        raise ResultFileError(f"{what} contains NaN or infinite values")
    return array


def _check_history(result, source):
    history = result["history"]
    if not isinstance(history, list):
        raise ResultFileError(f"{source}: 'history' must be a list (of lists of best F per swarm)")
    if not history:
        return
    rows = [row if isinstance(row, list) else [row] for row in history]
    width = len(rows[0])
    if width == 0 or any(len(row) != width for row in rows):
        raise ResultFileError(
            f"{source}: every generation in 'history' must list the same number of swarms")
    try:  # NaN (null in the JSON) marks a failed evaluation: allowed, drawn as a gap
        np.asarray(rows, dtype=float)
    except (TypeError, ValueError):
        raise ResultFileError(f"{source}: 'history' must hold numbers") from None
    names = result.get("swarm_names")
    if names is not None and (not isinstance(names, list) or len(names) != width):
        raise ResultFileError(
            f"{source}: 'swarm_names' must list one name per swarm ({width}), got {names!r}")


def _check_trajectory(trajectory, n_joints, source):
    t = _array(trajectory["t"], np.shape(trajectory["t"]), f"{source}: 'trajectory.t'")
    if t.ndim != 1 or t.size < 2:
        raise ResultFileError(f"{source}: 'trajectory.t' must be a list of at least 2 times")
    if np.any(np.diff(t) <= 0):
        raise ResultFileError(f"{source}: 'trajectory.t' must be strictly increasing")
    for name, columns in _COLUMNS.items():
        if name not in trajectory:  # required fields were checked by the caller
            continue
        cols = n_joints if columns is None else columns
        _array(trajectory[name], (t.size, cols), f"{source}: 'trajectory.{name}'")
    quaternions = np.asarray(trajectory["base_quaternion_wxyz"], dtype=float)
    norms = np.linalg.norm(quaternions, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise ResultFileError(
            f"{source}: 'trajectory.base_quaternion_wxyz' rows must be unit quaternions "
            f"(norms range {norms.min():.4g} to {norms.max():.4g})")
