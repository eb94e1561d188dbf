"""Planner settings from TOML files layered over the paper's case study (``configs/paper.toml``).

Without a user config the default method (``configs/default.toml``: the B-spline family and the
attitude stage) is layered over it; a user config is layered over the paper's case alone, so
``configs/paper.toml`` is the paper's own method. A user config only needs the keys it changes.
Giving ``target_joints`` replaces the default ``target_position`` (and vice versa). Unknown
sections or keys, wrong types and non-finite numbers are errors that name the key.
"""

from __future__ import annotations

import difflib
import json
import re
import sys
from pathlib import Path

from planner.collision.environment import ENVIRONMENT_KEYS, environment_from_tables, frame_target
from planner.config.settings import Settings, SolverSettings, TrajectorySettings
from planner.config.values import boolean as _boolean
from planner.config.values import integer as _integer
from planner.config.values import limit as _limit
from planner.config.values import nonnegative as _nonnegative
from planner.config.values import number as _number
from planner.config.values import ranged as _ranged
from planner.config.values import string as _string
from planner.config.values import vector as _vector
from planner.core.data import data_dir
from planner.core.errors import ConfigError
from planner.core.io import read_bytes
from planner.core.lie import rotation_to_quaternion_wxyz
from planner.core.ranges import (
    CLEARANCE_RANGE,
    DURATION_RANGE,
    MAX_STEPS,
    PEAK_ATTITUDE_RANGE,
    SEARCH_BOUND_RANGE,
    WEIGHT_RANGE,
    check_range,
)
from planner.dynamics.rollout import Discretization
from planner.model.arms import STANDARD_ARMS
from planner.model.mount import composed_arm
from planner.problem.objective import Weights
from planner.problem.task import (
    DEFAULT_DURATION,
    DESIRED_BASE_MODES,
    MAX_APPROACH_DISTANCE,
    MINIMUM_TIME,
    TIME_OPTIMAL,
    Task,
    checked_twist,
)

#: ``[task] desired_base`` of a config that does not set it: the pose the free drift reaches
#: (the initial pose at rest, so every plan without a base twist is unchanged).
DEFAULT_DESIRED_BASE = "drift"

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Folder of the shipped configs (see :mod:`planner.core.data`).
CONFIG_DIR = data_dir("configs")
#: Folder of the shipped robots and their SRDFs.
ROBOT_DIR = data_dir("robots")
#: The paper's case study and method: defaults for every key.
PAPER_CONFIG = CONFIG_DIR / "paper.toml"
#: The default method, layered over :data:`PAPER_CONFIG` when no user config is given.
DEFAULT_CONFIG = CONFIG_DIR / "default.toml"
#: Names accepted for ``[robot] urdf`` / ``--robot`` besides URDF paths
#: (:mod:`planner.model.arms`).
STANDARD_ROBOTS = tuple(STANDARD_ARMS)


def _clearance(key, v):
    """A clearance [m]: a number >= 0 within :data:`planner.core.ranges.CLEARANCE_RANGE`."""
    return check_range(key, _nonnegative(key, v), CLEARANCE_RANGE, ConfigError, " m")


def _approach(key, v):
    """``[task] approach_distance`` [m]: 0 (off) or in (0, MAX_APPROACH_DISTANCE]."""
    d = _number(key, v)
    if not (d == 0 or 0 < d <= MAX_APPROACH_DISTANCE):
        raise ConfigError(f"{key} must be 0 (off) or a distance in (0, "
                          f"{MAX_APPROACH_DISTANCE:g}] m, got {v!r}")
    return d


def _twist(key, v):
    """``[task] base_twist``: 6 finite numbers within the bounds of planner.core.ranges."""
    return checked_twist(_vector(6)(key, v), ConfigError, key).tolist()


def _desired_base(key, v):
    """``[task] desired_base``: one of :data:`planner.problem.task.DESIRED_BASE_MODES`."""
    if not (isinstance(v, str) and v in DESIRED_BASE_MODES):
        raise ConfigError(f"{key} must be one of {', '.join(map(repr, DESIRED_BASE_MODES))}, "
                          f"got {v!r}")
    return v


SCHEMA = {
    "robot": {"urdf": _string, "ee_frame": _string, "srdf": _string},
    "task": {
        "base_position": _vector(3), "base_quaternion_wxyz": _vector(4),
        "joint_initial": _vector(), "target_position": _vector(3), "target_joints": _vector(),
        "duration": lambda k, v: v if isinstance(v, str) and v in MINIMUM_TIME
        else _ranged(DURATION_RANGE, " s")(k, v),
        "rate_limit": _limit(urdf=True),
        "acceleration_limit": _limit(urdf=False), "clearance": _clearance,
        "desired_base_position": _vector(3), "desired_base_quaternion_wxyz": _vector(4),
        "target_ik": _string, "reach": _string, "target_frame": _string,
        "base_twist": _twist, "desired_base": _desired_base,
        "target_orientation_wxyz": _vector(4), "approach_distance": _approach,
    },
    # [[environment]]: a list of tables, one per body (planner.collision.environment)
    "environment": {key: None for key in ENVIRONMENT_KEYS},
    "objective": {},  # one scale per registered term of F, see _objective_keys
    "trajectory": {},  # kind and the options of the registered families, see _trajectory_keys
    "search": {"bound": _ranged(SEARCH_BOUND_RANGE, " rad")},
    "rollout": {"steps": lambda k, v: _integer(k, v, 1, MAX_STEPS),
                "order": lambda k, v: _integer(k, v)},
    "optimizer": {"name": _string, "seed": lambda k, v: _integer(k, v, 0),
                  "generations": lambda k, v: _integer(k, v, 0),
                  "polish_evaluations": lambda k, v: _integer(k, v, 0),
                  "refine": _boolean},
}


#: ``[task] duration`` meaning "the least t_f within the limits" (planner.solve.mintime); the
#: values are :data:`planner.problem.task.MINIMUM_TIME`.
MINIMUM_DURATION = TIME_OPTIMAL


def _objective_keys() -> dict:
    """``[objective]`` keys: the scale of every registered term (planner.problem.objective.TERMS).

    Beside them ``attitude_tolerance_deg``: the final attitude as a constraint instead
    (planner.solve.attitude), in (0, 180] degrees, and ``peak_attitude_deg``: the bound on the
    base attitude change along the motion (in :data:`~planner.core.ranges.PEAK_ATTITUDE_RANGE`).
    """
    from planner.problem.objective import TERMS

    keys = {term.config_key: _ranged(WEIGHT_RANGE) for term in TERMS.values()}
    keys["attitude_tolerance_deg"] = _ranged((0.0, 180.0), " deg")
    keys["peak_attitude_deg"] = _ranged(PEAK_ATTITUDE_RANGE, " deg")
    return keys


def _option_check(default):
    """The check of a family option, by the type of its default."""
    if isinstance(default, bool):
        return _boolean
    if isinstance(default, int):
        return lambda k, v: _integer(k, v, 1)
    if isinstance(default, float):
        return _number
    return _string


def _trajectory_keys() -> dict:
    """``[trajectory]`` keys: ``kind`` and every option of a registered family."""
    from planner.paths.family import FAMILIES, family_options

    family_options("paper")  # registers the shipped families
    keys = {"kind": _string}
    for kind in FAMILIES:
        for name, default in family_options(kind).items():
            keys.setdefault(name, _option_check(default))
    return keys


def _section(name: str) -> dict:
    if name == "objective":
        return _objective_keys()
    return _trajectory_keys() if name == "trajectory" else SCHEMA[name]


def sections_of(key: str) -> list:
    """The sections that have a key named ``key`` (for a message that says where it goes)."""
    return [name for name in SCHEMA if key in _section(name)]


def _check_trajectory(section: dict, source) -> None:
    """The kind is registered and every option given is one of its own."""
    from planner.core.errors import TaskError
    from planner.paths.family import family_options

    kind = section.get("kind", "paper")
    try:
        valid = family_options(kind)
    except TaskError as exc:
        raise ConfigError(f"{source}: [trajectory] kind: {exc}") from None
    for key in section:
        if key != "kind" and key not in valid:
            raise ConfigError(f"{source}: [trajectory] {key} is not an option of kind "
                              f"{kind!r} (its options: {', '.join(valid) or 'none'})")


def read_toml(path) -> dict:
    """Parse a TOML file; errors name the file and the problem."""
    data = read_bytes(path, "config file", ConfigError)
    try:
        return tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config {path} is not valid TOML: {exc}") from None
    except ValueError as exc:  # e.g. an integer over Python's 4300-digit conversion limit
        raise ConfigError(f"config {path} has a value Python cannot read: {exc}") from None


def _did_you_mean(name, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def validate(raw: dict, source) -> dict:
    """Check sections, keys and value types of a parsed config; return the checked values."""
    out = {}
    for section, values in raw.items():
        if section not in SCHEMA:
            home = [name for name in SCHEMA if section in _section(name)]
            if home and not isinstance(values, dict):
                raise ConfigError(f"{source}: key '{section}' must be in its section: put it "
                                  f"under [{home[0]}]")
            raise ConfigError(f"{source}: unknown section [{section}]"
                              f"{_did_you_mean(section, SCHEMA)}; valid sections: "
                              f"{', '.join(SCHEMA)}")
        if section == "environment":  # checked with the config's folder (load_settings)
            if not isinstance(values, list):
                raise ConfigError(f"{source}: environment must be [[environment]] tables, "
                                  "one per body")
            out[section] = values
            continue
        if not isinstance(values, dict):
            raise ConfigError(f"{source}: '{section}' must be a [{section}] table")
        checked = {}
        keys = _section(section)
        for key, value in values.items():
            if key not in keys:
                raise ConfigError(f"{source}: unknown key '{key}' in [{section}]"
                                  f"{_did_you_mean(key, keys)}; valid keys: "
                                  f"{', '.join(keys)}")
            checked[key] = keys[key](f"{source}: [{section}] {key}", value)
        targets = [k for k in ("target_position", "target_joints", "target_frame")
                   if k in checked]
        if section == "task" and len(targets) > 1:
            raise ConfigError(f"{source}: give only one of {' and '.join(targets)} (one target: "
                              "target_position, target_joints or target_frame)")
        out[section] = checked
    return out


def _resolve_robot(value: str, folder: Path) -> str:
    if value in STANDARD_ROBOTS:
        return value
    return str((folder / value).resolve())


def shipped_srdf(name: str) -> Path | None:
    """The SRDF shipped for standard arm ``name`` (``robots/<name>.srdf``), or None."""
    path = ROBOT_DIR / f"{name}.srdf"
    return path if path.is_file() else None


def companion_config(urdf) -> Path:
    """The config that goes with a URDF: the ``.toml`` file of the same name beside it."""
    return Path(urdf).with_suffix(".toml")


def composed_companion(urdf_name: str) -> tuple[str, str] | None:
    """``(file name, text)`` of the companion config of a composed arm's URDF ``urdf_name``.

    None for a URDF that is not a standard arm's composition. The command line and
    :meth:`planner.results.pipeline.PlanResult.write` save it beside the composed URDF, so that
    planning that URDF by its path plans the same task.
    """
    name = composed_arm(urdf_name)
    if name is None:
        return None
    return companion_config(urdf_name).name, companion_config_text(name, urdf_name)


def companion_config_text(name: str, urdf_name: str) -> str:
    """The companion config of a composed URDF: ``configs/<name>.toml`` pointing at it.

    ``[robot] urdf`` names the composed file relative to the config, so the pair can move
    together; ``[robot] srdf`` names the shipped SRDF by its absolute path; the shipped file's
    leading comment is replaced by one saying where it came from.
    """
    text = (CONFIG_DIR / f"{name}.toml").read_text().lstrip()
    while text.startswith("#"):
        text = text.split("\n", 1)[1].lstrip() if "\n" in text else ""
    text = re.sub(r'(?m)^urdf\s*=.*$', f"urdf = {json.dumps(urdf_name)}", text, count=1)
    srdf = shipped_srdf(name)
    if srdf is not None:
        text = re.sub(r'(?m)^srdf\s*=.*$', f"srdf = {json.dumps(str(srdf))}", text, count=1)
    return (f"# Written by `python -m planner.solve --robot {name}`: the config of {urdf_name}.\n"
            f"# `--robot {urdf_name}` uses it when no --config is given.\n\n" + text)


def load_settings(config=None, robot=None, overrides: dict | None = None,
                  source: str = "overrides", default_method: bool = True) -> Settings:
    """Layer ``config`` (a TOML path) over the paper's case study, then ``overrides``.

    Parameters
    ----------
    config : path, optional
        User config, layered over ``configs/paper.toml`` alone. When omitted,
        :data:`DEFAULT_CONFIG` (the default method) is layered over ``configs/paper.toml``, then,
        when ``robot`` is a standard arm, ``configs/<robot>.toml``, and when ``robot`` is a URDF
        path, its :func:`companion_config` if it exists (``planner.cli.solve`` writes one beside
        every composed URDF).
    robot : str, optional
        A URDF path or standard arm name that replaces the config's ``[robot] urdf``.
    overrides : dict, optional
        ``{section: {key: value}}`` as a TOML file would hold them, layered last with the same
        checks (a wrong section or key is a :class:`ConfigError` naming it, from ``source``); a
        relative ``[robot] urdf`` is relative to the working folder. Not a config file: not in
        ``Settings.sources``.
    default_method : bool
        False: no :data:`DEFAULT_CONFIG` layer without a config either (the paper's method, e.g.
        for ``--coefficients``, the paper family's coefficients).

    ``[robot] srdf`` (a path relative to its config file) goes with the ``urdf`` of the same
    or an earlier layer: a later layer's (or ``robot``'s) other URDF drops it. A standard arm
    without one has its shipped :func:`shipped_srdf`.
    """
    layers = [PAPER_CONFIG]
    if config is None and default_method:
        layers.append(DEFAULT_CONFIG)
    if config is not None:
        layers.append(Path(config))
    elif robot in STANDARD_ROBOTS and (CONFIG_DIR / f"{robot}.toml").is_file():
        layers.append(CONFIG_DIR / f"{robot}.toml")
    elif robot is not None and robot not in STANDARD_ROBOTS and companion_config(robot).is_file():
        layers.append(companion_config(robot))
    merged: dict = {section: {} for section in SCHEMA}
    robot_value = srdf_value = None
    environment = ()
    # (values, where they come from, the folder a relative [robot] urdf or srdf is in)
    tables = [(read_toml(path), path, path.parent) for path in layers]
    if overrides:
        tables.append((overrides, source, Path.cwd()))
    for raw, label, folder in tables:
        values = validate(raw, label)
        if "environment" in values:  # a layer's bodies replace the earlier layers'
            try:
                environment = environment_from_tables(values.pop("environment"), folder)
            except ConfigError as exc:
                raise ConfigError(f"{label}: {exc}") from None
        task = values.get("task", {})
        for key in ("target_position", "target_joints", "target_frame"):
            if key in task:  # one target: a layer's replaces the earlier layers'
                for other in {"target_position", "target_joints", "target_frame"} - {key}:
                    merged["task"].pop(other, None)
        if "target_joints" in task:
            merged["task"].pop("target_orientation_wxyz", None)
        for section, entries in values.items():
            merged[section].update(entries)
        section = values.get("robot", {})
        if "urdf" in section:
            urdf = _resolve_robot(section["urdf"], folder)
            if urdf != robot_value:
                srdf_value = None
            robot_value = urdf
        if "srdf" in section:
            srdf_value = str((folder / section["srdf"]).resolve())
    if robot is not None:
        urdf = robot if robot in STANDARD_ROBOTS else str(Path(robot).resolve())
        if urdf != robot_value:
            srdf_value = None
        robot_value = urdf
    if srdf_value is None and robot_value in STANDARD_ROBOTS:
        srdf = shipped_srdf(robot_value)
        srdf_value = None if srdf is None else str(srdf)
    _check_trajectory(merged["trajectory"], tables[-1][1])
    return Settings(robot=robot_value, srdf=srdf_value,
                    ee_frame=merged["robot"].get("ee_frame", "end_effector"),
                    task=_task(merged["task"], environment),
                    weights=Weights.from_config(merged["objective"]),
                    attitude_tolerance_deg=merged["objective"].get("attitude_tolerance_deg"),
                    peak_attitude_deg=merged["objective"].get("peak_attitude_deg"),
                    minimum_time=_minimum_time(merged["task"]),
                    search_bound=merged["search"]["bound"],
                    rollout=_discretization(merged["rollout"]),
                    optimizer=SolverSettings(**merged["optimizer"]),
                    sources=tuple(map(str, layers)),
                    trajectory=_trajectory(merged["trajectory"]))


def _minimum_time(values: dict) -> str | None:
    """``[task] duration`` as a minimum-time mode (None: a number of seconds)."""
    duration = values.get("duration")
    return duration if isinstance(duration, str) else None


def _task(values: dict, environment: tuple = ()) -> Task:
    if _minimum_time(values) is not None:  # searched at the nominal duration
        values = {**values, "duration": DEFAULT_DURATION}
    values = {"desired_base": DEFAULT_DESIRED_BASE, **values, "environment": environment}
    if "target_frame" in values:  # the pose of a body's frame: position and orientation
        pose = frame_target(environment, values.pop("target_frame"))
        quat = rotation_to_quaternion_wxyz(pose.rotation)
        values.update(target_position=pose.translation.copy(), target_orientation_wxyz=quat)
    try:
        return Task(**values)
    except TypeError as exc:
        raise ConfigError(f"incomplete [task]: {exc}") from None


def _discretization(values: dict) -> Discretization:
    try:
        return Discretization(**values)
    except ValueError as exc:
        raise ConfigError(f"[rollout]: {exc}") from None


def _trajectory(values: dict) -> TrajectorySettings:
    options = dict(values)
    kind = options.pop("kind", "paper")
    return TrajectorySettings(kind=kind, options=tuple(sorted(options.items())))
