"""The table of a sweep: one row per planned point, streamed into Parquet under ``OUT/``.

Layout of a sweep folder::

    OUT/manifest.json            what was swept (grid, resolved config, robot, budget, seed)
    OUT/rows/point-000007.parquet   one row per finished point, written atomically

A point's file appears whole or not at all (written beside, then renamed), so an interrupted or
crashed sweep leaves only finished rows, and the set of files says which points are done.
:func:`read_rows` reads them back as one ``pandas.DataFrame`` ordered by point.

Columns: ``point`` (index in the grid), ``x``, ``y``, ``z`` (target [m]), ``reached``,
``collision_free`` (None when the plan does not say), ``F``, ``term_<name>`` for each term of F,
``attitude_final_deg`` and ``attitude_peak_deg`` (base attitude change at the end and its peak
during the motion [deg], the peak None when the plan does not report it),
``base_position_error_m``, ``ee_miss_m`` (end effector to target at the end of the plan, after
the correction of eqs. (6.8)-(6.9) if the paper's reach made one [m]; ``reached`` is this within
:data:`planner.results.outcome.REACHED_TOLERANCE`),
``evaluations``, ``wall_s`` (on the worker [s]), ``seed``, ``worker``, ``error`` (why an
unreachable point has no plan) and ``ffplanner`` (the version that planned it: a resumed sweep
may mix them). The manifest records the version that started the sweep as ``ffplanner``.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from planner.core.errors import OutputError, PlannerError
from planner.core.io import atomic_write_bytes, atomic_write_json, json_text, read_bytes
from planner.core.version import package_version

#: Types of the fixed columns; ``term_<name>`` columns are float64.
COLUMNS = {
    "point": pa.int64(), "x": pa.float64(), "y": pa.float64(), "z": pa.float64(),
    "reached": pa.bool_(), "collision_free": pa.bool_(), "F": pa.float64(),
    "attitude_final_deg": pa.float64(), "attitude_peak_deg": pa.float64(),
    "base_position_error_m": pa.float64(), "ee_miss_m": pa.float64(),
    "evaluations": pa.int64(), "wall_s": pa.float64(), "seed": pa.int64(),
    "worker": pa.string(), "error": pa.string(), "ffplanner": pa.string(),
}
#: Manifest fields that must match for a folder to be resumed, with what they mean.
MANIFEST_KEYS = {"targets_sha256": "grid", "config_sha256": "config", "robot": "robot",
                 "generations": "--generations", "seed": "--seed"}
#: Columns every row file must hold (older versions wrote fewer of the others).
REQUIRED = ("point", "x", "y", "z", "reached", "F", "attitude_final_deg", "seed")
#: The name of a row file; ``rows/`` holds only these (and hidden files, e.g. a write's temporary).
ROW_NAME = re.compile(r"point-(\d{6})\.parquet")


class SweepFolderError(PlannerError):
    """A sweep folder was tampered with: a row file or ``rows/`` itself is not the sweep's."""


def _norm(vector) -> float:
    return float(np.linalg.norm(np.asarray(vector, dtype=float)))


def row_from_document(doc: dict, *, point: int, target, seed: int, wall_s: float,
                      worker: str | None) -> dict:
    """The row of one plan from its result document (``result_document``'s).

    Fields a plan may not report are read with defaults: ``reached`` True, ``collision_free``
    None (no collision geometry), ``base_peak`` None, ``ee_miss`` the first motion's miss.
    """
    peak = doc.get("base_peak") or {}
    collision_free = doc.get("collision_free")
    row = {
        "point": point, "x": float(target[0]), "y": float(target[1]), "z": float(target[2]),
        "reached": bool(doc.get("reached", True)),
        "collision_free": None if collision_free is None else bool(collision_free),
        "F": float(doc["fitness"]),
        "attitude_final_deg": float(doc["base_error"]["attitude_deg"]),
        "attitude_peak_deg": peak.get("attitude_deg"),
        "base_position_error_m": _norm(doc["base_error"]["position"]),
        "ee_miss_m": float(doc["ee_miss"]) if "ee_miss" in doc else _norm(doc["ee_final_error"]),
        "evaluations": int(doc["evaluations"]), "wall_s": float(wall_s), "seed": int(seed),
        "worker": worker, "error": None, "ffplanner": doc.get("ffplanner"),
    }
    row.update({f"term_{name}": float(value) for name, value in doc["terms"].items()})
    return row


def unreachable_row(*, point: int, target, seed: int, wall_s: float, worker: str | None,
                    error: str) -> dict:
    """The row of a point no plan can reach (the inverse kinematics found no joint solution)."""
    row = dict.fromkeys(COLUMNS)
    row.update(point=point, x=float(target[0]), y=float(target[1]), z=float(target[2]),
               reached=False, F=float("nan"), wall_s=float(wall_s), seed=int(seed),
               worker=worker, error=error, ffplanner=package_version())
    return row


def row_table(row: dict) -> pa.Table:
    """One row as an Arrow table with the sweep's column types."""
    fields = [pa.field(name, COLUMNS.get(name, pa.float64())) for name in row]
    return pa.Table.from_pylist([row], schema=pa.schema(fields))


def settings_record(settings) -> dict:
    """The resolved settings of a sweep as JSON values, with the URDF's content hash."""
    record = settings.record()
    path = Path(settings.robot)
    record["urdf_sha256"] = (hashlib.sha256(path.read_bytes()).hexdigest()
                             if path.is_file() else None)
    return record


def sweep_manifest(grid, settings, generations, seed: int) -> dict:
    """What a sweep folder holds; two runs may share a folder only if these agree."""
    record = settings_record(settings)
    return {
        "grid": grid.spec, "points": len(grid), "shape": grid.shape,
        "targets_sha256": grid.digest,
        "config_sha256": hashlib.sha256(json_text(record).encode()).hexdigest(),
        "robot": settings.robot, "generations": generations, "seed": int(seed),
        "config_files": list(settings.sources), "settings": record,
        "ffplanner": package_version(),
    }


class SweepStore:
    """The sweep folder ``out``: its manifest and its rows."""

    def __init__(self, out):
        self.out = Path(out)
        self.manifest_path = self.out / "manifest.json"
        self.rows_dir = self.out / "rows"

    def manifest(self) -> dict | None:
        """The stored manifest, or None for a folder without a sweep."""
        if not self.manifest_path.exists() and not self.manifest_path.is_symlink():
            return None
        data = read_bytes(self.manifest_path, "sweep manifest", OutputError)
        try:
            manifest = json.loads(data.decode("utf-8"))
        except (ValueError, RecursionError) as exc:
            raise OutputError(f"{self.manifest_path} is not a sweep manifest ({exc}); choose "
                              "another --out") from None
        if not isinstance(manifest, dict):
            raise OutputError(f"{self.manifest_path} is not a sweep manifest (not a JSON "
                              "object); choose another --out")
        return manifest

    def check(self, manifest: dict) -> None:
        """Raise :class:`OutputError` naming what differs from the folder's sweep, if any."""
        stored = self.manifest()
        if stored is None:
            if self.rows_dir.exists():
                raise OutputError(f"{self.out} has rows but no manifest.json; choose another "
                                  "--out")
            return
        differ = [what for key, what in MANIFEST_KEYS.items() if stored.get(key) != manifest[key]]
        if differ:
            detail = (f" (grid '{stored.get('grid')}' there, '{manifest['grid']}' now)"
                      if "grid" in differ else "")
            raise OutputError(f"{self.out} holds a different sweep: its {', '.join(differ)} "
                              f"differ{'s' if len(differ) == 1 else ''}{detail}; rerun with the "
                              "same options to resume, or choose another --out")

    def create(self, manifest: dict) -> None:
        """Create the folder and write the manifest (kept if it is already there)."""
        self._check_rows_dir()
        try:
            self.rows_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create {self.rows_dir}: {exc.strerror or exc}") from None
        if not self.manifest_path.is_file():
            atomic_write_json(self.manifest_path, manifest)

    def path(self, point: int) -> Path:
        """The file of a point's row."""
        return self.rows_dir / f"point-{point:06d}.parquet"

    def _check_rows_dir(self) -> None:
        if self.rows_dir.is_symlink() or (self.rows_dir.exists() and not self.rows_dir.is_dir()):
            raise SweepFolderError(f"{self.rows_dir} is not a folder of rows (a file or a "
                                   "symlink): move it away, or choose another --out")

    def row_files(self) -> dict:
        """``{point: path}`` of the row files; anything else in ``rows/`` is refused.

        Hidden files (a temporary left by a write that was killed) are skipped.

        Raises
        ------
        SweepFolderError
            If ``rows/`` is not a folder, or holds a name other than ``point-NNNNNN.parquet``.
        """
        self._check_rows_dir()
        if not self.rows_dir.is_dir():
            return {}
        files = {}
        for path in sorted(self.rows_dir.iterdir()):
            if path.name.startswith("."):
                continue
            match = ROW_NAME.fullmatch(path.name)
            if match is None:
                raise SweepFolderError(f"{path} is not a row file of a sweep (they are named "
                                       "point-NNNNNN.parquet): move it away")
            files[int(match.group(1))] = path
        return files

    def finished(self) -> set:
        """Indices of the points whose row is written (:meth:`row_files`)."""
        return set(self.row_files())

    def write(self, row: dict) -> Path:
        """Write one row atomically (a reader sees the whole file or none)."""
        buffer = io.BytesIO()
        pq.write_table(row_table(row), buffer)
        return atomic_write_bytes(self.path(row["point"]), buffer.getvalue())

    def read(self, points: int | None = None, targets=None):
        """All finished rows as a ``pandas.DataFrame`` ordered by ``point``.

        Each file is read bounded and checked: one row of the sweep's columns whose ``point``
        is its file's, below ``points`` and at its grid target (``targets``, shape (N, 3) [m])
        when these are given.

        Raises
        ------
        SweepFolderError
            Naming the first file that is not such a row (truncated, empty, another table, a
            point from another grid).
        """
        if targets is not None:
            targets = np.asarray(targets, dtype=float)
            points = len(targets)
        tables = [_row_file(path, point, points, targets)
                  for point, path in self.row_files().items()]
        if not tables:
            return pa.schema(list(COLUMNS.items())).empty_table().to_pandas()
        table = pa.concat_tables(tables, promote_options="default")
        return table.to_pandas().sort_values("point", ignore_index=True)


def _row_file(path: Path, point: int, points: int | None, targets) -> pa.Table:
    """The one-row table of ``path``, checked (:meth:`SweepStore.read`)."""
    def refuse(why: str):
        return SweepFolderError(f"{path} is not a row of this sweep ({why}): move it away, or "
                                "rerun the sweep into another --out")

    data = read_bytes(path, "sweep row file", SweepFolderError)
    try:
        table = pq.read_table(pa.BufferReader(data))
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise refuse(f"not a Parquet table: {' '.join(str(exc).split()).split('. ')[0]}") \
            from None
    names = set(table.column_names)
    missing = [name for name in REQUIRED if name not in names]
    if missing:
        raise refuse(f"no column {', '.join(missing)}")
    for field in table.schema:
        want = COLUMNS.get(field.name, pa.float64() if field.name.startswith("term_") else None)
        if want is not None and field.type != want and field.type != pa.null():
            raise refuse(f"column {field.name} is {field.type}, not {want}")
    if table.num_rows != 1:
        raise refuse(f"{table.num_rows} rows, not 1")
    row = table.slice(0, 1).to_pylist()[0]
    if row["point"] != point:
        raise refuse(f"it holds point {row['point']}")
    if points is not None and point >= points:
        raise refuse(f"point {point} of a grid of {points} points")
    if row["reached"] is None:
        raise refuse("reached is null")
    if targets is not None:
        xyz = [row["x"], row["y"], row["z"]]
        if None in xyz or not np.array_equal(np.asarray(xyz, float), targets[point]):
            raise refuse(f"target {xyz} is not point {point} of the grid")
    return table


def read_rows(out):
    """The rows of the sweep folder ``out`` (:meth:`SweepStore.read`)."""
    return SweepStore(out).read()
