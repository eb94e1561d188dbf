"""A self-contained meshcat page without a server: record the commands, write one HTML file.

:class:`RecordingWindow` stands in for meshcat's ``ViewerWindow``: a ``meshcat.Visualizer`` built
on it keeps the scene tree in this process (the same bookkeeping the meshcat server does) and
``Visualizer.static_html()`` returns one HTML page that inlines the meshcat viewer script and
every command (geometry, meshes, transforms, animation). The page loads nothing from the
network and needs no server: open it from ``file://``.

The commands are stored gzip-compressed (meshes are XML: a UR5 page shrinks from 10 MB to
3 MB) and replayed in the order they were recorded, animations last, once all are decompressed,
so that the page does not depend on the order in which asynchronous loads complete. Opening it
needs a browser with ``DecompressionStream`` (Chrome/Edge 80, Firefox 113, Safari 16.4).
"""

from __future__ import annotations

import base64
import gzip
import html
import struct
from pathlib import Path

import meshcat
import umsgpack

_VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"

#: Style of the caption (``#plan-info``), in the static page and in the live viewer.
CAPTION_CSS = ("position: absolute; left: 10px; top: 8px; color: #e8ecf2; "
               "font: 13px/1.45 system-ui, sans-serif; pointer-events: none; white-space: pre;")

_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<link rel="icon" href="data:,">
<style>
body {{ margin: 0; overflow: hidden; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#plan-info {{ {caption_css} }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="plan-info">{info}</div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  // The scene: meshcat commands (msgpack), each prefixed by its length (4 bytes, big endian),
  // gzip-compressed, base64-encoded. They are replayed in order once all are decompressed.
  var scene = "{scene}";
  var text = atob(scene);
  var packed = new Uint8Array(text.length);
  for (var i = 0; i < text.length; i++) {{ packed[i] = text.charCodeAt(i); }}
  var info = document.getElementById("plan-info");
  if (typeof DecompressionStream === "undefined") {{
    info.textContent = "This browser cannot decompress the scene (no DecompressionStream): " +
      "open the page in a current Chrome, Firefox, Edge or Safari.";
    return;
  }}
  var stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("gzip"));
  new Response(stream).arrayBuffer().then(function (buffer) {{
    var bytes = new Uint8Array(buffer);
    var view = new DataView(buffer);
    for (var offset = 0; offset < bytes.length; ) {{
      var size = view.getUint32(offset);
      viewer.handle_command_bytearray(bytes.slice(offset + 4, offset + 4 + size));
      offset += 4 + size;
    }}
  }}).catch(function (error) {{
    console.error("cannot load the scene:", error);
    info.textContent = "Cannot load the scene: " + error;
  }});
}})();
</script>
</body>
</html>
"""


def pack_commands(commands) -> str:
    """Return ``commands`` (msgpack bytes) length-prefixed, gzip-compressed, base64-encoded."""
    blob = b"".join(struct.pack(">I", len(c)) + c for c in commands)
    return base64.b64encode(gzip.compress(blob, compresslevel=6, mtime=0)).decode("ascii")


def unpack_commands(scene: str) -> list:
    """Inverse of :func:`pack_commands`: return the decoded commands (dicts)."""
    blob = gzip.decompress(base64.b64decode(scene))
    commands, offset = [], 0
    while offset < len(blob):
        (size,) = struct.unpack_from(">I", blob, offset)
        commands.append(umsgpack.unpackb(blob[offset + 4:offset + 4 + size]))
        offset += 4 + size
    return commands


class _Node(dict):
    """One path of the scene tree: its object, properties, transform and animation."""

    def __init__(self):
        super().__init__()
        self.object = None
        self.properties = []
        self.transform = None
        self.animation = None

    def find(self, path):
        node = self
        for name in path:
            node = node.setdefault(name, _Node())
        return node

    def walk(self):
        yield self
        for child in self.values():
            yield from child.walk()


class RecordingWindow:
    """Drop-in for ``meshcat.visualizer.ViewerWindow`` that records instead of sending.

    Parameters
    ----------
    title : str
        Title of the HTML page.
    info : str
        Text shown in the top-left corner of the page (plain text, may span lines).
    """

    web_url = None

    def __init__(self, title: str = "MeshCat", info: str = ""):
        self.title = title
        self.info = info
        self.tree = _Node()

    def send(self, command) -> None:
        """Record a meshcat command (anything with a ``lower()`` method)."""
        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        if kind == "set_object":
            node = self.tree.find(path)
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            self.tree.find(path).properties.append(packed)
        elif kind == "set_transform":
            self.tree.find(path).transform = packed
        elif kind == "set_animation":
            self.tree.find(path).animation = packed
        elif kind == "delete":
            if path:
                parent = self.tree.find(path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = _Node()
        else:
            raise ValueError(f"meshcat command '{kind}' cannot be recorded in a static page")

    def commands(self) -> list[bytes]:
        """Return the recorded commands (msgpack bytes) in replay order, animations last."""
        scene, animations = [], []
        for node in self.tree.walk():
            if node.object is not None:
                scene.append(node.object)
            scene.extend(node.properties)
            if node.transform is not None:
                scene.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return scene + animations

    def get_scene(self) -> str:
        """Return the self-contained HTML page (what ``Visualizer.static_html()`` returns)."""
        viewer_js = _VIEWER_JS.read_text()
        if "</script" in viewer_js.lower():  # pragma: no cover - not the case in meshcat 0.3
            viewer_js = viewer_js.replace("</script", "<\\/script")
        return _PAGE.format(title=html.escape(self.title), info=html.escape(self.info),
                            caption_css=CAPTION_CSS,
                            viewer_js=viewer_js, scene=pack_commands(self.commands()))

    def open(self):  # pragma: no cover - there is nothing to open
        """Do nothing: a recording has no live page."""
        return self

    def close(self):
        """Do nothing: there is no server to stop."""
