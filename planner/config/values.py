"""The checks of config values: each takes the key (for the message) and the value.

A check returns the value as the planner uses it, or raises :class:`ConfigError` naming the key
and what it must be. :data:`planner.config.files.SCHEMA` maps every key to one of these.
"""

from __future__ import annotations

import math

from planner.core.errors import ConfigError
from planner.core.ranges import check_range


def number(key, v):
    """A finite number."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{key} must be a number, got {v!r}")
    try:
        value = float(v)
    except OverflowError:  # an integer too large for a float
        raise ConfigError(f"{key} is too large for a number ({len(str(abs(v)))} digits)") \
            from None
    if not math.isfinite(value):
        raise ConfigError(f"{key} must be a finite number, got {v}")
    return value


def positive(key, v):
    """A finite number > 0."""
    v = number(key, v)
    if v <= 0:
        raise ConfigError(f"{key} must be > 0, got {v:g}")
    return v


def ranged(bounds, unit=""):
    """A check of a number > 0 within ``bounds`` (see :func:`planner.core.ranges.check_range`)."""
    def check(key, v):
        return check_range(key, positive(key, v), bounds, ConfigError, unit)
    return check


def nonnegative(key, v):
    """A finite number >= 0."""
    v = number(key, v)
    if v < 0:
        raise ConfigError(f"{key} must be >= 0, got {v:g}")
    return v


def integer(key, v, minimum=None, maximum=None):
    """An integer, optionally within [minimum, maximum]."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{key} must be an integer, got {v!r}")
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        shown = v if abs(v) < 10 ** 30 else f"an integer of {len(str(abs(v)))} digits"
        within = (f">= {minimum}" if maximum is None
                  else f"between {minimum} and {maximum}")
        raise ConfigError(f"{key} must be {within}, got {shown}")
    return v


def boolean(key, v):
    """True or false."""
    if not isinstance(v, bool):
        raise ConfigError(f"{key} must be true or false, got {v!r}")
    return v


def string(key, v):
    """A non-empty string."""
    if not isinstance(v, str) or not v:
        raise ConfigError(f"{key} must be a non-empty string, got {v!r}")
    return v


def vector(size=None):
    """A check of a list of numbers (of ``size`` numbers if given)."""
    def check(key, v):
        if not isinstance(v, list):
            raise ConfigError(f"{key} must be a list of numbers, got {v!r}")
        if size is not None and len(v) != size:
            raise ConfigError(f"{key} must have {size} numbers, got {len(v)}")
        return [number(f"{key}[{i}]", x) for i, x in enumerate(v)]
    return check


def limit(urdf: bool):
    """A joint limit: a number > 0 for every joint, a list of one per joint, or "urdf"."""
    def check(key, v):
        if isinstance(v, str):
            if urdf and v == "urdf":
                return v
            raise ConfigError(f"{key} must be a number > 0, a list with one per joint"
                              + (' or "urdf"' if urdf else "") + f", got {v!r}")
        if isinstance(v, list):
            values = vector()(key, v)
            if not values or min(values) <= 0:
                raise ConfigError(f"{key} must be a non-empty list of numbers > 0, got {v}")
            return values
        return positive(key, v)
    return check
