"""Bounded input and atomic output.

Input files must be regular files of bounded size (:func:`read_bytes`): the zero device or a FIFO
given as a URDF fails at once instead of filling memory or hanging.

Output is atomic: one file is written to a temporary file beside it, then renamed; a set of files
(``result.json``, figures, the composed URDF) is built in a staging folder (:func:`staged_output`)
and moved into place only when all of it exists (a staging folder a killed run left behind is
removed by the next: :func:`remove_stale_stages`). A reader (or a run that is interrupted or fails
midway) sees either the old files or the whole new set. Only regular files are replaced: a
symlink, FIFO or device in the way is refused before any work (:func:`check_output_file`). A
folder that is one unit (a ROS 2 bag) is built beside its place and replaces its predecessor
whole (:func:`replaced_folder`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import stat
import tempfile
import time
from pathlib import Path

from planner.core.errors import OutputError, PlannerError

#: Largest input file read [bytes] (URDFs, configs, result files are far smaller).
MAX_INPUT_BYTES = 256 * 2 ** 20
#: Longest file name component [bytes] (Linux NAME_MAX).
NAME_MAX = 255
#: Characters of the target's name in its staging folder's (which adds the PID and a suffix).
STAGE_NAME = 60
#: Age [s] after which a staging folder whose process is gone is removed by the next run.
STALE_STAGE_S = 600.0


def read_bytes(path, what: str, error: type = PlannerError) -> bytes:
    """Read a file; a missing, folder or unreadable path raises ``error`` naming ``what``.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is, for the message (``"URDF"``, ``"config file"``, ...).
    error : type
        The :class:`PlannerError` subclass to raise.
    """
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; regular files ignore it.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise error(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise error(f"{what} path is a folder, not a file: {path}") from None
    except (OSError, ValueError) as exc:
        raise error(f"cannot read {what} {path}: {getattr(exc, 'strerror', None) or exc}") \
            from None
    info = os.fstat(fd)
    problem = None
    if stat.S_ISDIR(info.st_mode):
        problem = f"{what} path is a folder, not a file: {path}"
    elif not stat.S_ISREG(info.st_mode):
        problem = f"{what} {path} is not a regular file (a device, FIFO or socket)"
    elif info.st_size > MAX_INPUT_BYTES:
        problem = (f"{what} {path} is {info.st_size / 2 ** 20:.0f} MiB; at most "
                   f"{MAX_INPUT_BYTES // 2 ** 20} MiB are read")
    if problem is not None:
        os.close(fd)
        raise error(problem)
    with os.fdopen(fd, "rb") as fh:
        try:
            return fh.read(MAX_INPUT_BYTES + 1)
        except OSError as exc:
            raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None


def check_path_names(path, what: str = "output path") -> None:
    """Raise :class:`OutputError` if ``path`` is empty or has a name longer than NAME_MAX bytes."""
    text = os.fspath(path)
    if not text:
        raise OutputError(f"the {what} is empty: give a file or folder name")
    for part in Path(text).parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise OutputError(f"the {what} has a name of {len(os.fsencode(part))} bytes "
                              f"({part[:20]}...); at most {NAME_MAX} are allowed")


def check_output_file(path) -> Path:
    """Check that ``path`` can be replaced by a regular file; return it.

    Raises
    ------
    OutputError
        If the name is empty or too long, or something other than a regular file is in the way
        (a symlink, even to a regular file, a folder, FIFO or device: replacing it would change
        what it is).
    """
    check_path_names(path, "output file")
    path = Path(path)
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    if stat.S_ISLNK(info.st_mode):
        raise OutputError(f"cannot write {path}: it is a symlink; give the file it points to "
                          "or remove the link")
    if stat.S_ISDIR(info.st_mode):
        raise OutputError(f"cannot write {path}: it is a folder; give a file name")
    if not stat.S_ISREG(info.st_mode):
        raise OutputError(f"cannot write {path}: it is not a regular file (a device, FIFO or "
                          "socket) and would be replaced")
    return path


def check_parent_folder(path, what: str) -> Path:
    """Check that the folder ``path`` goes into exists and is writable; return ``path``.

    ``what`` starts the message (``"--out out.csv"``, ``"cannot write map.png"``).
    """
    folder = Path(path).absolute().parent
    if not folder.is_dir():
        raise OutputError(f"{what}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{what}: folder {folder} is not writable")
    return Path(path)


def check_output_dir(path, files=()) -> Path:
    """Fail early, without creating anything, if ``path`` cannot become the output folder.

    Parameters
    ----------
    path : path-like
        The output folder (it may not exist yet; a symlink to a folder is followed).
    files : sequence of str
        Names, relative to ``path``, of the files that will be replaced
        (:func:`check_output_file`); a name ending in ``/`` is a folder that will receive files.
    """
    check_path_names(path, "output folder")
    path = Path(path)
    if path.is_symlink() and not path.exists():
        raise OutputError(f"output folder {path} is a dangling symlink (to {os.readlink(path)})")
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"cannot write into {path}: it is a file, not a folder; choose "
                              "another output folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"output folder {path} is not writable")
        for name in files:
            if name.endswith("/"):
                _check_folder(path / name.rstrip("/"))
            else:
                check_output_file(path / name)
        return path
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot create output folder {path}: {parent} is not a writable "
                          "folder")
    return path


def _check_folder(path: Path) -> None:
    """Raise :class:`OutputError` unless ``path`` is missing or a real (not symlinked) folder."""
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        raise OutputError(f"cannot write into {path}: it is not a folder (or is a symlink); "
                          "move it away")


def _check_merge(source: Path, target: Path) -> None:
    """Check, before anything moves, that every file under ``source`` can replace its twin."""
    for entry in source.iterdir():
        dest = target / entry.name
        if entry.is_dir():
            _check_folder(dest)
            if dest.is_dir():
                _check_merge(entry, dest)
        else:
            check_output_file(dest)


def _merge(source: Path, target: Path) -> None:
    """Move the files under ``source`` into ``target`` (renames on one file system)."""
    for entry in sorted(source.iterdir()):
        dest = target / entry.name
        if entry.is_dir():
            dest.mkdir(exist_ok=True)
            _merge(entry, dest)
            entry.rmdir()
        else:
            os.replace(entry, dest)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):  # another user's, or not a pid
        return pid > 0
    return True


def remove_stale_stages(folder, prefix: str) -> list:
    """Remove the staging folders of :func:`staged_output` a killed run left in ``folder``.

    A stage is named ``{prefix}{pid}-{random}.tmp``; it is stale when no process ``pid`` runs and
    it was last changed over :data:`STALE_STAGE_S` ago (a live run's stage, even one of another
    PID namespace sharing the folder, is recent). Returns the folders removed. Errors are
    ignored: the run goes on, and a later one retries.
    """
    pattern = re.compile(re.escape(prefix) + r"(\d+)-[A-Za-z0-9_]+\.tmp")
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match is None or not entry.is_dir(follow_symlinks=False):
            continue
        try:
            old = now - entry.stat(follow_symlinks=False).st_mtime > STALE_STAGE_S
        except OSError:
            continue
        if old and not _pid_alive(int(match.group(1))):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    return removed


@contextlib.contextmanager
def staged_output(target):
    """Build a set of output files in a staging folder, moved into ``target`` on success.

    Yields the staging folder: write every file there. When the block ends without an
    exception the files are moved into ``target`` by renames (a new ``target`` is the staging
    folder renamed: all or nothing; an existing one receives each file by ``os.replace``, files
    of ``target`` not written are kept). On any exception, ``KeyboardInterrupt`` included, the
    staging folder and any folder created for it are removed and ``target`` is unchanged.

    Raises
    ------
    OutputError
        If the staging folder cannot be created or the files cannot be moved.
    """
    target = Path(target)
    created = []  # parents made for a new target, removed again on failure
    merge = target.is_dir()
    try:
        if merge:
            folder, prefix = target, ".staging-"
        else:
            for parent in reversed(target.absolute().parents):
                if not parent.exists():
                    parent.mkdir()
                    created.append(parent)
            folder, prefix = target.absolute().parent, f".{target.name[:STAGE_NAME]}-"
        remove_stale_stages(folder, prefix)
        stage = Path(tempfile.mkdtemp(dir=folder, prefix=f"{prefix}{os.getpid()}-",
                                      suffix=".tmp"))
    except OSError as exc:
        for folder in reversed(created):
            folder.rmdir()
        raise OutputError(f"cannot create output folder {target}: {exc.strerror or exc}") \
            from None
    try:
        yield stage
        os.chmod(stage, 0o755)
        if merge:
            _check_merge(stage, target)
            _merge(stage, target)
            stage.rmdir()
        else:
            os.rename(stage, target)
    except BaseException as exc:
        shutil.rmtree(stage, ignore_errors=True)
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                folder.rmdir()
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
        if isinstance(exc, OutputError):  # name the file as the user knows it
            raise OutputError(str(exc).replace(str(stage), str(target))) from None
        raise


@contextlib.contextmanager
def replaced_folder(target):
    """Build a folder that replaces ``target`` whole (a ROS 2 bag: one unit, never merged).

    Yields a path that does not exist yet, in a hidden folder beside ``target``: create the new
    folder there. When the block ends without an exception it is renamed to ``target``; an
    existing ``target`` folder is first renamed away and then removed, so a reader sees the old
    folder, for an instant none, then the whole new one, never a mixture. On any exception,
    ``KeyboardInterrupt`` included, everything written is removed and ``target`` is unchanged.
    Checking that ``target`` may be replaced is the caller's.

    Raises
    ------
    OutputError
        If the hidden folder cannot be created, nothing was created at the yielded path, or the
        renames fail.
    """
    target = Path(target)
    try:
        holder = Path(tempfile.mkdtemp(dir=target.absolute().parent, prefix=f".{target.name}-",
                                       suffix=".tmp"))
    except OSError as exc:
        raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
    new = holder / target.name
    try:
        yield new
        if not new.is_dir():
            raise OutputError(f"cannot write {target}: nothing was written")
        if target.is_dir() and not target.is_symlink():
            old = Path(tempfile.mkdtemp(dir=holder, prefix="old-"))
            os.rename(target, old)  # replaces the empty folder old
            try:
                os.rename(new, target)
            except BaseException:
                os.rename(old, target)
                raise
        else:
            os.rename(new, target)
    except BaseException as exc:
        shutil.rmtree(holder, ignore_errors=True)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
        raise
    shutil.rmtree(holder, ignore_errors=True)  # the replaced folder, if any


def prepare_output_dir(path) -> Path:
    """Create ``path`` if needed and check it is a writable folder.

    Raises
    ------
    OutputError
        If ``path`` is an existing file, cannot be created, or is not writable.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"output path {path} is a file, not a folder: choose another --out")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output folder {path}: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {path} is not writable")
    return path


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (a reader sees the old file or the whole new one).

    Raises
    ------
    OutputError
        If the file cannot be written (the folder is missing or read-only, the disk is full, ...).
        Nothing is left behind: the temporary file is removed on any failure, including
        ``KeyboardInterrupt``.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _finite_or_null(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no inf or nan)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {key: _finite_or_null(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_null(value) for value in obj]
    return obj


def json_text(obj) -> str:
    """``obj`` as the indented, standard JSON text the planner writes.

    Keys keep their insertion order and every scalar of a top-level key fits on one line, so two
    documents that differ only in a scalar field differ only in that line. Non-finite floats
    (e.g. the best value of a swarm that never found a finite one) are written as ``null``.
    """
    return json.dumps(_finite_or_null(obj), indent=2, allow_nan=False) + "\n"


def atomic_write_json(path, obj) -> Path:
    """Write ``obj`` as :func:`json_text` to ``path`` atomically."""
    return atomic_write_text(path, json_text(obj))
