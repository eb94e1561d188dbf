"""The live meshcat viewer of ``python -m viz.replay``: start it, show a scene, wait, stop it.

One mechanism for every live scene (a plan, a sweep): the server is started quietly (meshcat
prints its own banner), its URL printed, and it is stopped on Ctrl-C and on SIGTERM (kill,
systemd, CI timeouts) alike, so no meshcat server outlives the command.
"""

from __future__ import annotations

import contextlib
import io
import signal
import sys
import time
import webbrowser

import meshcat


@contextlib.contextmanager
def live_visualizer():
    """A ``meshcat.Visualizer`` on its own server, stopped when the block ends (or on SIGTERM)."""
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its own banner
        vis = meshcat.Visualizer()
    server = vis.window.server_proc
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
