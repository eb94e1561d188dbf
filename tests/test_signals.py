"""Signals sent to a real ``python -m planner.solve`` (issue 18) and ``ffplanner solve``.

Double SIGINT 20 ms apart keeps the plan; SIGTERM saves it with exit 143; SIGINT during the
imports exits quietly; SIGKILL of the main process leaves no worker alive 5 s later.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.slow,  # signals to command-line subprocesses
              pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs Linux /proc")]
#: Seconds a subprocess may take for work that normally takes well under one.
SLACK = 60


def _solve(*args):
    return subprocess.Popen([sys.executable, "-m", "planner.solve", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _children(pid: int) -> set[int]:
    found = set()
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as fh:
                found.update(int(c) for c in fh.read().split())
    except (FileNotFoundError, ProcessLookupError):
        pass
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def _searching(proc, children: int = 3) -> set[int]:
    """Wait until the worker pool runs and the search has done some generations.

    ``children`` processes: ``--workers 3`` is this process and two workers, and with exact
    reach a third child computes the refine's paper start meanwhile (planner.solve.background).
    """
    deadline = time.monotonic() + SLACK
    found: set[int] = set()
    while len(found) < children and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
        found = _children(proc.pid)
    assert len(found) == children, "the worker pool did not start"
    time.sleep(1.0)
    assert proc.poll() is None, "the search ended before it could be interrupted"
    return found


def _finish(proc, timeout=15):
    try:
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _saved_plan(out):
    doc = json.loads((out / "result.json").read_text())
    assert doc["interrupted"] is True and doc["status"] == "interrupted"
    assert np.isfinite(doc["fitness"]) and doc["generations"] > 0
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    return doc


def test_double_sigint_20_ms_apart_keeps_the_plan(tmp_path):
    out = tmp_path / "out"
    proc = _solve("--workers", "3", "--generations", "1000", "--out", str(out), "--quiet")
    workers = _searching(proc)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, stderr = _finish(proc)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "before a plan existed" not in stderr
    # one line for the interrupt; the saved plan's own flags (e.g. the attitude stage's
    # tolerance, not reached by an interrupted search) as warning lines before it
    lines = stderr.splitlines()
    assert lines[-1] == f"interrupted (SIGINT): the best plan so far in {out / 'result.json'}"
    assert all(line.startswith("warning: ") for line in lines[:-1]), stderr
    _saved_plan(out)
    time.sleep(0.5)
    assert not [pid for pid in workers if _alive(pid)]


def test_sigterm_saves_the_best_plan_and_exits_143(tmp_path):
    out = tmp_path / "out"
    proc = _solve("--workers", "3", "--generations", "1000", "--out", str(out), "--quiet")
    workers = _searching(proc)
    proc.send_signal(signal.SIGTERM)
    _, stderr = _finish(proc)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "SIGTERM" in stderr
    _saved_plan(out)
    time.sleep(0.5)
    assert not [pid for pid in workers if _alive(pid)]


def test_sighup_to_the_process_group_saves_the_best_plan_and_exits_129(tmp_path):
    out = tmp_path / "out"  # a closed terminal: SIGHUP to every process of the group
    proc = _solve("--workers", "3", "--generations", "1000", "--out", str(out), "--quiet")
    workers = _searching(proc)
    os.killpg(proc.pid, signal.SIGHUP)
    _, stderr = _finish(proc)
    assert proc.returncode == 129, stderr
    assert "Traceback" not in stderr and "SIGHUP" in stderr
    _saved_plan(out)
    time.sleep(0.5)
    assert not [pid for pid in workers if _alive(pid)]


def _maps_mention(pid: int, name: str) -> bool:
    try:
        with open(f"/proc/{pid}/maps") as fh:
            return name in fh.read()
    except (FileNotFoundError, ProcessLookupError):
        return False


@pytest.mark.parametrize("library", ["numpy", "pinocchio"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_the_imports_exits_quietly(signum, library, tmp_path):
    out = tmp_path / "out"
    proc = _solve("--out", str(out), "--quiet")
    deadline = time.monotonic() + SLACK
    while not _maps_mention(proc.pid, library) and time.monotonic() < deadline:
        time.sleep(0.002)  # the library is loading: the imports are under way
    proc.send_signal(signum)
    stdout, stderr = _finish(proc)
    assert proc.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert stderr.splitlines() == ["interrupted before a plan existed; result.json not written"]
    assert stdout == "" and not out.exists()


def test_sigkill_of_the_main_process_leaves_no_worker_alive(tmp_path):
    out = tmp_path / "out"
    proc = _solve("--workers", "3", "--generations", "100000", "--out", str(out), "--quiet")
    workers = _searching(proc)
    proc.kill()  # the main process only, not its process group
    proc.wait()
    deadline = time.monotonic() + 5.0
    while [pid for pid in workers if _alive(pid)] and time.monotonic() < deadline:
        time.sleep(0.05)
    survivors = [pid for pid in workers if _alive(pid)]
    for pid in survivors:  # do not leave them running if the test fails
        os.kill(pid, signal.SIGKILL)
    assert not survivors, "workers outlived the main process by 5 s"
    # the caller's pipes are closed once the last process of the run has exited
    assert proc.stdout.read() == "" and proc.stderr.read() == ""


def test_the_console_scripts_solve_holds_signals_during_the_imports(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "ffplanner_cli", "solve", "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + SLACK
    while not _maps_mention(proc.pid, "numpy") and time.monotonic() < deadline:
        time.sleep(0.002)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = _finish(proc)
    assert proc.returncode == 130, stderr
    assert stderr.splitlines() == ["interrupted before a plan existed; result.json not written"]
    assert stdout == "" and not out.exists()
