"""The README and the reference pages work as written.

The command blocks of README.md, then of docs/cli.md, run; the result.json table of
docs/results.md is ``planner.results.schema`` and what a run writes.

The ``bash`` blocks are run in order, line by line, in one fresh temporary folder (the blocks
build on each other as a reader's session does: the replay needs the plan the block before wrote),
with this interpreter first on PATH; the ``python`` blocks run as scripts there too. Each command
must exit 0 without an ``error:`` line or a traceback. Skipped, with the reason:

- ``pip install ...``: it installs the package, which this test already runs inside;
- ``python -m pytest``: the test suite itself; running it from here would recurse.

The live viewer (``python -m viz.replay RESULT`` without ``--html``) serves until Ctrl-C: it runs
until it prints its URL, then gets SIGINT and must exit with 130.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner import solve
from planner.config.files import PAPER_CONFIG
from planner.results.schema import FIGURE_FIELDS, REPLAY_FIELDS, RESULT_FIELDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
#: The pages whose command blocks run, in this order (one session: later blocks may use the
#: files earlier ones wrote).
PAGES = ("README.md", "docs/cli.md")
#: The reference page of the result.json fields.
RESULTS_PAGE = ROOT / "docs" / "results.md"
SKIP = {
    "pip install": "installs the package this test already runs inside",
    "python -m pytest": "the test suite itself: running it from here would recurse",
}
TIMEOUT = 600


def commands(block: str) -> list:
    return [line for line in block.splitlines() if line.strip() and not line.startswith("#")]


def blocks(text: str) -> list:
    """(language, text) of every fenced block of a page."""
    return re.findall(r"^```(\w*)\n(.*?)^```", text, flags=re.S | re.M)


RUNNABLE = [(lang, text) for page in PAGES for lang, text in blocks((ROOT / page).read_text())
            if lang in ("bash", "sh", "python")]
README_RUNNABLE = [(lang, text) for lang, text in blocks(README)
                   if lang in ("bash", "sh", "python")]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A fresh folder and an environment whose ``python`` is this interpreter."""
    folder = tmp_path_factory.mktemp("readme")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("CI", None)
    return folder, env


def is_server(line: str) -> bool:
    return line.startswith("python -m viz.replay") and "--html" not in line


def run_server(line, folder, env):
    proc = subprocess.Popen(line, shell=True, cwd=folder, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        first = proc.stdout.readline()
        assert re.search(r"http://\S+", first), (first, proc.stderr.read())
        deadline = time.monotonic() + 120
        while "Ctrl-C" not in proc.stdout.readline():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert proc.returncode in (130, -signal.SIGINT)


def assert_clean(done, what):
    # a command the page says is flagged ("# exit 3") must be: written, one warning per flag
    expected = 3 if "# exit 3" in what else 0
    assert done.returncode == expected, f"{what}\n{done.stdout}\n{done.stderr}"
    assert "Traceback" not in done.stderr and "error:" not in done.stderr, done.stderr


def test_the_readme_has_command_blocks():
    assert sum(lang == "bash" for lang, _ in README_RUNNABLE) >= 3
    lines = [line for lang, text in README_RUNNABLE if lang == "bash" for line in commands(text)]
    for first in ("python -m planner.solve", "python -m viz.replay", "python -m viz.figures",
                  "python -m planner.export"):
        assert any(line.startswith(first) for line in lines), f"README: no {first}"
    assert any("ur5_on_satellite.urdf" in line for line in lines)
    # both test tiers, and the exact command CI runs (.ci/run)
    assert any(line.startswith('python -m pytest -m "not slow"') for line in lines)
    assert "python -m pytest -n 2 --dist loadfile" in lines
    assert re.search(r"^python -m pytest -n 2 --dist loadfile$",
                     (ROOT / ".ci" / "run").read_text(), flags=re.M)


@pytest.mark.parametrize("page", ["README.md"] + sorted(
    str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")))
def test_every_relative_link_leads_to_a_file(page):
    path = ROOT / page
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text()):
        if "://" not in target:
            assert (path.parent / target).exists(), f"{page} links to a missing {target}"


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(RUNNABLE)))
def test_readme_block_runs_as_written(session, index):
    folder, env = session
    lang, text = RUNNABLE[index]
    if lang == "python":
        script = folder / f"block{index}.py"
        script.write_text(text)
        done = subprocess.run([sys.executable, str(script)], cwd=folder, env=env,
                              capture_output=True, text=True, timeout=TIMEOUT)
        assert_clean(done, text)
        return
    for line in commands(text):
        if any(line.startswith(prefix) for prefix in SKIP):
            continue
        if is_server(line):
            run_server(line, folder, env)
            continue
        done = subprocess.run(line, shell=True, cwd=folder, env=env, capture_output=True,
                              text=True, timeout=TIMEOUT)
        assert_clean(done, line)


def test_every_skip_is_a_readme_line():
    lines = [line for _, text in RUNNABLE for line in commands(text)]
    for prefix in SKIP:
        assert any(line.startswith(prefix) for line in lines), f"stale skip: {prefix}"


def readme_fields() -> dict:
    """{field: meaning} of the result.json table of docs/results.md."""
    section = RESULTS_PAGE.read_text().split("\n## Fields", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        if line.startswith("| `"):
            first, meaning = line.split("|")[1], "|".join(line.split("|")[2:])
            for name in re.findall(r"`([^`]+)`", first):
                rows[name] = meaning
    return rows


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("fields")
    # the paper's method: the default method's attitude stage costs the fast tier ~15 s
    assert solve.main(["--config", str(PAPER_CONFIG), "--generations", "1", "--workers", "1",
                       "--quiet", "--out", str(out)]) == 0
    return json.loads((out / "result.json").read_text())


def test_readme_lists_every_written_field_and_no_other(written):
    fields = readme_fields()
    assert sorted(set(written) - set(fields)) == [], "written but not in docs/results.md"
    assert sorted(set(fields) - set(written)) == [], "in docs/results.md but not written"


def test_readme_table_is_the_schema_and_the_writer_follows_it(written):
    names = list(readme_fields())
    assert names == list(RESULT_FIELDS), \
        "docs/results.md and planner.results.schema differ (or their order)"
    assert list(written) == [f for f in RESULT_FIELDS if f in written]
    tops = {field.split(".")[0] for field in REPLAY_FIELDS + FIGURE_FIELDS}
    assert tops <= set(RESULT_FIELDS)


def test_readme_lists_the_keys_of_every_object_field(written):
    fields = readme_fields()
    for name, value in written.items():
        if isinstance(value, dict):
            named = set(re.findall(r"`([^`]+)`", fields[name]))
            assert set(value) <= named, \
                f"{name}: {sorted(set(value) - named)} not in docs/results.md"
