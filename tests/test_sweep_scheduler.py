"""``planner.sweep --scheduler`` at something that is not a Dask scheduler: one error line within
the timeout (a tiny TCP server on the loopback plays the impostor)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import pytest

from planner.cli.sweep import check_scheduler
from planner.cli.sweep import main as sweep_main
from planner.core.errors import PlannerError

BOX = "box:0.4,0.8,0.9,1.3,0.1714,0.1714:2"


@contextlib.contextmanager
def impostor(behaviour):
    """A TCP server on 127.0.0.1 that ``behaviour(conn)`` each connection; yields its port."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(0.1)
    stop = threading.Event()
    conns = []

    def serve():
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            conns.append(conn)
            with contextlib.suppress(OSError):
                behaviour(conn)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield server.getsockname()[1]
    finally:
        stop.set()
        thread.join(5)
        for conn in conns:
            conn.close()
        server.close()


def _garbage(conn):  # a frame length of 0xffff... bytes: Dask would try to allocate exabytes
    conn.sendall(b"\xff" * 64)


def _silent(conn):  # accepts and never answers
    pass


def _http(conn):
    conn.settimeout(1)
    with contextlib.suppress(OSError):
        conn.recv(4096)
    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")


@pytest.mark.parametrize("behaviour", [_garbage, _silent, _http])
def test_an_impostor_is_refused_within_the_timeout(behaviour):
    with impostor(behaviour) as port:
        start = time.monotonic()
        with pytest.raises(PlannerError, match="cannot connect to the Dask scheduler"):
            check_scheduler(f"tcp://127.0.0.1:{port}", timeout=1.0)
        assert time.monotonic() - start < 3.0


@pytest.mark.parametrize("address, why", [
    ("tls://127.0.0.1:{port}", "certificates"), ("ws://127.0.0.1:{port}", "not supported"),
    ("tcp://127.0.0.1:notaport", "not an address"),
])
def test_addresses_it_cannot_use_are_named(address, why):
    with impostor(_garbage) as port:
        with pytest.raises(PlannerError, match=why):
            check_scheduler(address.format(port=port), timeout=1.0)


def test_the_sweep_at_a_garbage_server_is_one_error_line(tmp_path, capsys):
    out = tmp_path / "sweep"
    with impostor(_garbage) as port:
        assert sweep_main(["--grid", BOX, "--out", str(out), "--generations", "1",
                           "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot connect to the Dask scheduler"), err
    assert not out.exists()


@pytest.mark.slow
def test_a_real_scheduler_passes_the_check():
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, dashboard_address=":0", processes=False,
                      protocol="tcp://") as cluster:
        check_scheduler(cluster.scheduler_address, timeout=5.0)
