"""Where the shipped configs and robots are: the repository's ``configs/`` and ``robots/``.

In a source checkout (and an editable install) they are the folders at the top of the
repository, the files users read and edit. A regular install (``pip install .``) puts copies
inside the package, as ``planner/_data/configs`` and ``planner/_data/robots``
(pyproject.toml, ``[tool.setuptools.package-dir]``), so the planner runs from any folder.
"""

from __future__ import annotations

from pathlib import Path

#: The ``planner`` package folder (this module is ``planner/core/data.py``).
_PACKAGE = Path(__file__).resolve().parent.parent


def data_dir(name: str) -> Path:
    """The folder of shipped files ``name`` (``"configs"`` or ``"robots"``)."""
    installed = _PACKAGE / "_data" / name
    return installed if installed.is_dir() else _PACKAGE.parent / name


#: Folder of the shipped configs (configs/paper.toml, ur5.toml, panda.toml).
CONFIG_DIR = data_dir("configs")
#: Folder of the shipped robots (robots/paper_6dof.urdf).
ROBOT_DIR = data_dir("robots")
