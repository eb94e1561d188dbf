"""The version of the running ``ffplanner``: what ``result.json`` and ``ffplanner --version`` say.

The running code's own ``pyproject.toml`` comes first: a source checkout (editable or not) is
the code that runs, while the installed distribution's metadata may describe another tree (an
editable install of a second checkout) or be older than the file. An installed wheel has no
``pyproject.toml`` beside its package, so there the distribution's metadata
(:func:`importlib.metadata.version`) answers; neither found: ``"0+unknown"``.
"""

from __future__ import annotations

import functools
import sys
from importlib import metadata
from pathlib import Path

#: The distribution's name (pyproject.toml ``[project] name``).
DISTRIBUTION = "ffplanner"
#: The version when neither a source checkout nor an installed distribution says one.
UNKNOWN = "0+unknown"
#: The repository's pyproject.toml in a source checkout (this module is planner/core/version.py).
_PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def _checkout_version(path: Path) -> str | None:
    """``[project] version`` of the ffplanner ``pyproject.toml`` at ``path``, or None."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - the tomli dependency of Python 3.10
        import tomli as tomllib
    try:
        project = tomllib.loads(path.read_text()).get("project", {})
    except (OSError, ValueError):
        return None
    if project.get("name") != DISTRIBUTION or not isinstance(project.get("version"), str):
        return None
    return project["version"]


@functools.cache
def package_version() -> str:
    """The ffplanner version of the running code (read once)."""
    found = _checkout_version(_PYPROJECT)
    if found is not None:
        return found
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return UNKNOWN
