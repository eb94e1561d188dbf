"""Replay a plan in meshcat: ``python -m viz.replay out/result.json``.

Without ``--html`` a meshcat server is started and its URL printed; the page shows the robot
(base and arm) moving along the plan, the end-effector path (cyan line), the target (red ball,
drawn on top), the start point (green), the corrected end point if any (pink), and the base path
(orange) and system centre of mass (white), magnified; the caption (robot, plan, legend) is shown
in the page, above the framed scene. The motion loops; Ctrl-C exits (code 130).

With ``--html FILE`` no server is started: one self-contained HTML file is written (meshcat's
viewer, the geometry, meshes and the animation inlined) that opens offline from ``file://``.

Bad input (missing file, not JSON, missing fields, unknown robot) prints one line on stderr and
exits with code 2, writing nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import webbrowser
from pathlib import Path

import meshcat
import umsgpack

from planner.core.errors import OutputError, PlannerError
from planner.core.io import atomic_write_bytes, check_output_file
from planner.results.schema import REPLAY_FIELDS

from .collision import add_collision
from .live import live_visualizer, wait_for_ctrl_c
from .result import load_result, resolve_robot
from .scene import PlanScene, add_plan
from .static_html import CAPTION_CSS, RecordingWindow
from .sweep_scene import is_sweep, replay_sweep


class _Parser(argparse.ArgumentParser):
    """Argument parser whose usage errors are one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """Return the command-line parser."""
    parser = _Parser(prog="python -m viz.replay", description=__doc__.splitlines()[0])
    parser.add_argument("result", type=Path, help="result.json written by python -m "
                        "planner.solve, or a "
                        "folder written by python -m planner.sweep")
    parser.add_argument("--time-scale", type=_positive, default=1.0, metavar="X",
                        help="playback speed: plan seconds per wall-clock second (default 1; "
                             "2 plays twice as fast)")
    parser.add_argument("--no-loop", action="store_true",
                        help="play once and hold the final pose instead of looping")
    parser.add_argument("--html", type=Path, metavar="FILE",
                        help="write a self-contained HTML animation to FILE instead of "
                             "starting a server")
    parser.add_argument("--open", action="store_true",
                        help="open the viewer (or the HTML file) in the default web browser")
    parser.add_argument("--collision", action="store_true",
                        help="also draw the collision geometry at the plan's closest approach "
                             "and mark the closest pair (viz/collision.py)")
    return parser


def caption(result: dict, urdf: Path, scene: PlanScene, time_scale: float, loop: bool) -> str:
    """Return the caption of the plan: robot, optimizer, fitness, playback, colour legend."""
    parts = [urdf.stem]
    if result.get("optimizer"):
        parts.append(str(result["optimizer"]) + (f" (seed {result['seed']})"
                                                 if result.get("seed") is not None else ""))
    if isinstance(result.get("fitness"), (int, float)):
        parts.append(f"F = {result['fitness']:.4g}")
    t = result["trajectory"]["t"]
    parts.append(f"t_f = {t[-1] - t[0]:.3g} s played at {time_scale:g}x"
                 + (", looping" if loop else ", once"))
    return "   ".join(parts) + "\n" + scene.legend


def write_html(result: dict, urdf: Path, out: Path, time_scale: float = 1.0,
               loop: bool = True, collision: bool = False) -> int:
    """Write the static HTML animation of ``result`` to ``out`` atomically; return its size.

    Raises
    ------
    OutputError
        If the folder of ``out`` does not exist or cannot be written.
    """
    check_output_file(out)  # only a regular file is replaced (not a FIFO, symlink, device)
    folder = out.absolute().parent
    if not folder.is_dir():
        raise OutputError(f"cannot write {out}: folder {folder} does not exist")
    window = RecordingWindow(title=f"{urdf.stem}: plan replay")
    vis = meshcat.Visualizer(window=window)
    scene = add_plan(vis, result, urdf, time_scale=time_scale, loop=loop)
    window.info = caption(result, urdf, scene, time_scale, loop) + (
        "\n" + add_collision(vis, result, urdf).caption if collision else "")
    page = vis.static_html().encode("utf-8")
    atomic_write_bytes(out, page)
    return len(page)


#: JavaScript that puts the caption in meshcat's own page (``#plan-info``, as in the static page)
#: and returns the handler of a "caption" button that shows or hides it.
_CAPTION_JS = """(function () {
  var info = document.getElementById("plan-info");
  if (!info) {
    info = document.createElement("div");
    info.id = "plan-info";
    info.style.cssText = %s;
    document.body.appendChild(info);
  }
  info.textContent = %s;
  return function () { info.hidden = !info.hidden; };
})()"""


class _CaptionCommand:
    """A meshcat ``set_control`` command that shows ``text`` in the live viewer's page.

    The viewer evaluates a control's ``callback`` (JavaScript source) when it adds the control:
    here that adds the caption element and a "caption" button in meshcat's controls. meshcat's
    server replays only scene commands to a page that connects later, so the command travels
    framed as a ``set_property`` of ``/plan-caption`` (kept and replayed by the server; the page
    dispatches on the message's own type, ``set_control``).
    """

    def __init__(self, text: str):
        self.text = text

    def lower(self) -> dict:
        return {"type": "set_control", "name": "caption", "path": "/plan-caption",
                "callback": _CAPTION_JS % (json.dumps(CAPTION_CSS), json.dumps(self.text))}


def show_caption(window, text: str) -> None:
    """Show ``text`` as the caption of meshcat's live page (also in pages opened later)."""
    data = _CaptionCommand(text).lower()
    window.zmq_socket.send_multipart([b"set_property", data["path"].encode("utf-8"),
                                      umsgpack.packb(data)])
    window.zmq_socket.recv()


def serve(result: dict, urdf: Path, time_scale: float = 1.0, loop: bool = True,
          open_browser: bool = False, collision: bool = False) -> None:
    """Start a meshcat server, draw the plan, print the URL and wait (until Ctrl-C)."""
    with live_visualizer() as vis:
        scene = add_plan(vis, result, urdf, time_scale=time_scale, loop=loop)
        text = caption(result, urdf, scene, time_scale, loop) + (
            "\n" + add_collision(vis, result, urdf).caption if collision else "")
        show_caption(vis.window, text)
        print(text, flush=True)
        wait_for_ctrl_c(vis, open_browser)


def main(argv=None) -> int:
    """Run the command line; return the exit code."""
    args = build_parser().parse_args(argv)
    try:
        if is_sweep(args.result):  # a folder written by python -m planner.sweep
            return replay_sweep(args)
        if args.html is not None:  # before any work: the page must have somewhere to go
            check_output_file(args.html)
        result = load_result(args.result, REPLAY_FIELDS)
        urdf = resolve_robot(result, args.result)
        if args.html is not None:
            size = write_html(result, urdf, args.html, args.time_scale, not args.no_loop,
                              args.collision)
            print(f"wrote {args.html} ({size / 1e6:.1f} MB): open it in a web browser, "
                  "no server or network needed")
            if args.open:
                webbrowser.open(args.html.resolve().as_uri())
        else:
            serve(result, urdf, args.time_scale, not args.no_loop, args.open, args.collision)
    except PlannerError as exc:
        print(f"viz.replay: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
