"""The live meshcat viewer of ``python -m viz.replay``: start it, show a scene, wait, stop it.

One mechanism for every live scene (a plan, a sweep): the server is started quietly, its URL
printed, and it is stopped on Ctrl-C and on SIGTERM (kill, systemd, CI timeouts) alike; on Linux
the kernel also kills it when the command dies by SIGKILL (:func:`start_server`), so no meshcat
server outlives the command.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
import webbrowser

import meshcat
from meshcat.servers.zmqserver import match_web_url, match_zmq_url
from meshcat.visualizer import ViewerWindow

from planner.core.errors import PlannerError

#: ``prctl`` option: the signal the kernel sends this process when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1


class _ServerWindow(ViewerWindow):
    """meshcat's window on a server this module started (:func:`start_server`)."""

    def __init__(self, server_proc, zmq_url: str, web_url: str):  # no super(): it would start
        self.server_proc, self.zmq_url, self.web_url = server_proc, zmq_url, web_url
        self.connect_zmq()


def _die_with(parent: int, libc):
    """A ``preexec_fn``: the server gets SIGKILL when ``parent`` dies, however it dies."""
    def prepare():
        if libc is not None:
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before prctl took effect
            os._exit(0)
    return prepare


def start_server() -> tuple:
    """Start meshcat's server as a child that dies with this process; ``(proc, zmq, web)``.

    As ``meshcat.servers.zmqserver.start_zmq_server_as_subprocess`` (the same command, its own
    session so a notebook's interrupt does not reach it), plus, on Linux,
    ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` in the child: a SIGKILL of the replay (which runs no
    cleanup) takes the server with it instead of leaving it under init.
    """
    libc = None
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)  # resolved here, not after the fork
            libc.prctl  # noqa: B018 - fail here if there is none
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.dirname(os.path.dirname(meshcat.__file__))
    proc = subprocess.Popen([sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True, preexec_fn=_die_with(os.getpid(), libc))
    line = ""
    while "zmq_url" not in line:
        line = proc.stdout.readline().decode("utf-8", "replace").strip()
        if proc.poll() is not None:
            raise PlannerError(f"the meshcat server exited at its start (code {proc.poll()})")
    zmq_url = match_zmq_url(line)
    web_url = match_web_url(proc.stdout.readline().decode("utf-8", "replace").strip())
    return proc, zmq_url, web_url


@contextlib.contextmanager
def live_visualizer():
    """A ``meshcat.Visualizer`` on its own server, stopped when the block ends (or on SIGTERM).

    The server dies with this process also when nothing here runs (SIGKILL): :func:`start_server`.
    """
    server, zmq_url, web_url = start_server()
    vis = meshcat.Visualizer(window=_ServerWindow(server, zmq_url, web_url))
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    try:
        print(f"meshcat viewer: {vis.url()}", flush=True)
        yield vis
    finally:
        server.kill()
        server.wait()


def wait_for_ctrl_c(vis, open_browser: bool = False) -> None:
    """Say how to quit, open the page if asked, and wait (until Ctrl-C or SIGTERM)."""
    print("press Ctrl-C to quit", flush=True)
    if open_browser:
        webbrowser.open(vis.url())
    while True:
        time.sleep(3600)
