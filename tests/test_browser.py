"""The replay in a real browser: headless Chromium (Debian's) driven by Playwright.

Playwright reports console errors, uncaught exceptions, failed loads and every request the page
makes. What is on screen is found by pixels: a screenshot, then another with one thing hidden
(the robot, the target, a marker, the caption), and the pixels that changed are that thing.
Skipped when Chromium or Playwright is missing, unless the environment variable CI is set.
"""

import io
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest
from PIL import Image
from test_viz import PAPER_URDF, ROOT, make_result, ur5_urdf

from viz import replay

pytestmark = pytest.mark.slow  # Chromium

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"

#: Flags that make headless Chromium render WebGL in software (SwiftShader) without a GPU,
#: without a sandbox (containers, root) and without any network traffic of its own.
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-extensions", "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
]
WIDTH, HEIGHT = 1000, 700

# Meshes under the robot's visuals node, and whether the animation is loaded (the last command).
JS_MESHES = """(() => {
  if (typeof viewer === "undefined") return -1;
  let n = 0;
  viewer.scene_tree.find(["meshcat", "plan", "robot", "visuals"]).object
    .traverse(o => { if (o.isMesh) n++; });
  return n;
})()"""
JS_ANIMATED = "typeof viewer !== 'undefined' && viewer.animator.actions.length > 0"
JS_CLOCK = "viewer.animator.mixer.time"
JS_FREEZE_HALFWAY = """() => { viewer.animator.pause();
  viewer.animator.seek(viewer.animator.duration / 2); }"""
JS_VISIBLE = """([path, visible]) => {
  viewer.set_property(["meshcat", "plan", ...path], "visible", visible); viewer.set_dirty(); }"""
JS_CAPTION_VISIBLE = """(visible) => {
  document.getElementById("plan-info").style.visibility = visible ? "visible" : "hidden"; }"""
JS_CAPTION_BOX = """() => { const r = document.getElementById("plan-info").getBoundingClientRect();
  return [r.left, r.top, r.right, r.bottom]; }"""


@pytest.fixture(scope="module")
def chromium():
    message = None
    if not Path(CHROMIUM).is_file():
        message = f"Chromium not found ({CHROMIUM}); apt-get install chromium"
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        message = "Playwright not installed; pip install -e '.[test]'"
    if message:
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        yield browser
        browser.close()


class Page:
    """One page of the browser, with what it logged and requested."""

    def __init__(self, browser):
        self.context = browser.new_context(viewport={"width": WIDTH, "height": HEIGHT},
                                           device_scale_factor=1)
        self.page = self.context.new_page()
        self.errors, self.requests = [], []
        self.page.on("console", lambda m: m.type in ("error", "assert")
                     and self.errors.append(f"console.{m.type}: {m.text}"))
        self.page.on("pageerror", lambda e: self.errors.append(f"exception: {e}"))
        self.page.on("requestfailed", lambda r: self.errors.append(
            f"load failed: {r.url} {r.failure}"))
        self.page.on("request", lambda r: self.requests.append(r.url))

    def goto(self, url):
        self.page.goto(url)

    def evaluate(self, expression, arg=None):
        return self.page.evaluate(expression, arg)

    def wait_for(self, expression, timeout=45.0):
        return self.page.wait_for_function(expression, timeout=timeout * 1000).json_value()

    def screenshot(self) -> np.ndarray:
        self.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        return np.asarray(Image.open(io.BytesIO(self.page.screenshot())).convert("RGB"))

    def close(self):
        self.context.close()


@pytest.fixture
def browser(chromium):
    page = Page(chromium)
    yield page
    page.close()


# ---------------------------------------------------------------------------------------------
# What the screenshots must show


def changed(before, after, threshold=30):
    """Mask of the pixels that differ between two screenshots."""
    return np.abs(before.astype(int) - after.astype(int)).sum(axis=2) > threshold


def without(browser, path, image):
    """Mask of the pixels of scene node ``path`` (under /meshcat/plan): hide it, compare."""
    browser.evaluate(JS_VISIBLE, [path, False])
    hidden = browser.screenshot()
    browser.evaluate(JS_VISIBLE, [path, True])
    return changed(image, hidden)


def box(mask):
    """Bounding box (left, top, right, bottom) of a non-empty mask, in pixels."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    assert rows.size, "nothing there"
    return cols[0], rows[0], cols[-1], rows[-1]


def assert_inside_frame(mask, what, bottom_free=False):
    """The thing is drawn, and wholly inside the frame: its box does not touch an edge.

    ``bottom_free``: it may extend below the bottom edge (the robot: the view frames the arm
    and the paths, a base body much larger than the arm then fills the lower part).
    """
    assert mask.sum() > 5, f"{what} is not visible"
    left, top, right, bottom = box(mask)
    assert left > 0 and top > 0 and right < WIDTH - 1, \
        f"{what} is cut off by the frame: box {left, top, right, bottom}"
    assert bottom_free or bottom < HEIGHT - 1, \
        f"{what} is cut off at the bottom: box {left, top, right, bottom}"


def overlaps(a, b):
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def robot_pixels(browser, n_meshes):
    """Check the robot is loaded and moving; return (screenshot, mask of the robot's pixels).

    The motion is frozen halfway through, so the screenshots do not depend on timing.
    """
    browser.wait_for(f"{JS_MESHES} >= {n_meshes}")
    clock = browser.evaluate(JS_CLOCK)
    time.sleep(0.3)
    assert browser.evaluate(JS_CLOCK) > clock, "the animation does not play"
    browser.evaluate(JS_FREEZE_HALFWAY)
    image = browser.screenshot()
    return image, without(browser, ["robot"], image)


def assert_framed(browser, image, robot):
    """Robot, target, base and CoM markers in the frame; the caption in the page, hiding none."""
    assert_inside_frame(robot, "the robot", bottom_free=True)
    target = without(browser, ["target"], image)
    assert_inside_frame(target, "the target")
    r, g, b = (image[target][:, k].astype(int) for k in range(3))
    assert ((r > 150) & (g < 120) & (b < 120)).mean() > 0.5, "the target is not red"
    for marker in ("base", "com"):
        assert_inside_frame(without(browser, [marker], image), f"the {marker} marker")
    browser.evaluate(JS_CAPTION_VISIBLE, False)
    no_caption = browser.screenshot()
    browser.evaluate(JS_CAPTION_VISIBLE, True)
    text = changed(image, no_caption)
    assert_inside_frame(text, "the caption")
    caption_box = browser.evaluate(JS_CAPTION_BOX)
    left, top, right, bottom = box(text)
    assert caption_box[0] <= left and right <= caption_box[2] + 1
    assert caption_box[1] <= top and bottom <= caption_box[3] + 1
    assert right - left > 300 and bottom - top > 25, "the caption is not its three lines"
    assert not overlaps(box(target), caption_box), "the caption hides the target"
    assert not overlaps(box(robot), caption_box), "the caption covers the robot"


def assert_not_blank(image):
    assert image.shape == (HEIGHT, WIDTH, 3)
    packed = image.astype(np.uint32) @ np.array([1 << 16, 1 << 8, 1], dtype=np.uint32)
    assert len(np.unique(packed)) > 300, "the page looks blank"


def golden(pixels):
    r, g, b = (pixels[:, k].astype(int) for k in range(3))
    return (r > 90) & (r - b > 60) & (g - b > 30)


def neutral_grey(pixels):
    return np.ptp(pixels.astype(int), axis=1) < 14


def open_page(tmp_path, browser, urdf):
    result = make_result(tmp_path, urdf)
    page = tmp_path / "replay.html"
    assert replay.main([str(result), "--html", str(page)]) == 0
    browser.goto(page.as_uri())
    browser.wait_for(JS_ANIMATED)
    return page


def assert_offline(browser):
    schemes = {urlparse(url).scheme for url in browser.requests}
    assert schemes <= {"file", "data", "blob"}, browser.requests


def test_static_page_of_the_paper_robot_renders_it(browser, tmp_path):
    open_page(tmp_path, browser, PAPER_URDF)
    image, robot = robot_pixels(browser, n_meshes=8)
    assert_not_blank(image)
    assert robot.mean() > 0.05, "the robot covers almost nothing"
    # The base is the URDF's gold cylinder: most of the robot's pixels are gold.
    assert golden(image[robot]).mean() > 0.5
    assert_framed(browser, image, robot)
    assert browser.evaluate("viewer.animator.duration") == pytest.approx(6.0)
    assert browser.errors == []
    assert_offline(browser)
    Image.fromarray(image).save(os.environ.get("REPLAY_SCREENSHOT", tmp_path / "paper.png"))


def test_static_page_of_the_ur5_renders_its_meshes(browser, tmp_path):
    open_page(tmp_path, browser, ur5_urdf())
    image, robot = robot_pixels(browser, n_meshes=7)
    assert_not_blank(image)
    assert robot.mean() > 0.005, "the robot covers almost nothing"
    # The UR5's .dae materials are neutral greys (and a blue-grey); the background is bluer.
    assert neutral_grey(image[robot]).mean() > 0.3
    assert_framed(browser, image, robot)
    assert browser.errors == []
    assert_offline(browser)


def test_live_viewer_shows_the_same_scene_and_caption(browser, tmp_path):
    result = make_result(tmp_path, PAPER_URDF)
    server = subprocess.Popen([sys.executable, "-m", "viz.replay", str(result)], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = server.stdout.readline().split()[-1]
        printed = []
        while "Ctrl-C" not in printed[-1:] and not (printed and "Ctrl-C" in printed[-1]):
            printed.append(server.stdout.readline())
            assert server.poll() is None, server.stderr.read()
        browser.goto(url)
        browser.wait_for(JS_ANIMATED)
        image, robot = robot_pixels(browser, n_meshes=8)
        assert_not_blank(image)
        assert golden(image[robot]).mean() > 0.5
        assert_framed(browser, image, robot)
        # the page shows the caption the terminal printed
        shown = browser.evaluate("document.getElementById('plan-info').textContent")
        assert shown.splitlines() == [line.rstrip("\n") for line in printed[:-1]]
        # meshcat's own server has no favicon: the browser's 404 for it is not the page's error.
        assert [e for e in browser.errors if "favicon.ico" not in e
                and "404" not in e] == []
        host = urlparse(url).netloc
        assert all(urlparse(u).netloc == host or u.startswith("data:")
                   for u in browser.requests), browser.requests
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    assert server.returncode == 130


def test_static_page_shows_the_bodies_of_the_environment(browser, tmp_path):
    """The client of configs/capture.toml is drawn: hiding its node changes client-coloured
    pixels inside the frame. With CAPTURE_RESULT set to a capture plan's result.json the page
    is that plan's (the README picture: CAPTURE_SCREENSHOT names the file to save)."""
    import json

    from planner.collision.environment import EnvironmentBody

    given = os.environ.get("CAPTURE_RESULT")
    if given:
        result = Path(given)
    else:
        result = make_result(tmp_path, PAPER_URDF)
        document = json.loads(result.read_text())
        client = EnvironmentBody("client", (0.7, 2.08, 0.17), urdf=str(ROOT / "robots" /
                                                                        "client.urdf"))
        document["environment"] = [client.as_dict()]
        result.write_text(json.dumps(document))
    page = tmp_path / "replay.html"
    assert replay.main([str(result), "--html", str(page)]) == 0
    browser.goto(page.as_uri())
    browser.wait_for(JS_ANIMATED)
    image, robot = robot_pixels(browser, n_meshes=8)
    client = without(browser, ["environment"], image)
    assert_inside_frame(client, "the client", bottom_free=True)
    assert client.mean() > 0.02, "the client covers almost nothing"
    # the bodies are drawn light silver (0xDDE3EA), shaded: brighter than the background,
    # neither gold (the satellite) nor blue
    pixels = image[client].astype(int)
    assert ((pixels.min(axis=1) > 110) & (np.ptp(pixels, axis=1) < 40)).mean() > 0.5, \
        "the client is not its colour"
    assert browser.errors == []
    assert_offline(browser)
    Image.fromarray(image).save(os.environ.get("CAPTURE_SCREENSHOT", tmp_path / "capture.png"))
