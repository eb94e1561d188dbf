"""Signals while the sweep's Dask cluster starts are held and acted on once it is up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from planner.cli.interrupts import signals_deferred

BOX = "box:0.4,0.8,0.9,1.3,0.1714,0.1714:2"  # 4 points
TINY = "[optimizer]\npolish_evaluations = 0\nrefine = false\n"


def test_signals_deferred_records_and_restores():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with signals_deferred() as received:
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)  # blocked in this thread (another may take it)
        time.sleep(0.05)
    assert sorted(received) == [signal.SIGINT, signal.SIGTERM]  # recorded, nothing raised
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143),
                                          (signal.SIGHUP, 129)])
def test_a_signal_during_the_cluster_start_stops_the_sweep(tmp_path, signum, code):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY)
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "planner.sweep", "--config", str(config),
                             "--grid", BOX, "--out", str(out), "--workers", "2",
                             "--generations", "1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + 60
    while not parent.children() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)  # the first child process: the cluster is starting
    descendants = parent.children(recursive=True)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "interrupted" in err, err
    assert len(list((out / "rows").glob("point-*.parquet"))) < 4
    gone, alive = psutil.wait_procs(descendants, timeout=15)
    assert not alive, alive
