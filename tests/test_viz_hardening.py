"""viz on a hostile result.json (issue 18): the same rules as the solver.

One ``error`` line, exit 2, no traceback, no C++ output, nothing written; JSON parsing is
bounded; a copied output folder replays with the URDF beside its result.json.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pytest

import viz.figures
from planner.cli.solve import main as solve
from planner.config.files import PAPER_CONFIG
from planner.core.errors import OutputError
from viz import figures, replay

ROOT = Path(__file__).resolve().parent.parent
PAPER_URDF = ROOT / "robots" / "paper_6dof.urdf"


@pytest.fixture(scope="module")
def result_path(tmp_path_factory):
    out = tmp_path_factory.mktemp("result") / "out"
    code = solve(["--config", str(PAPER_CONFIG), "--generations", "1", "--optimizer", "pso",
                  "--workers", "1", "--no-polish",
                  "--out", str(out), "--quiet"])
    assert code == 0
    return out / "result.json"


def _run(cli, path, out):
    if cli == "figures":
        return figures.main([str(path), "--out", str(out)])
    return replay.main([str(path), "--html", str(out)])


def _assert_one_line(capfd, code, *words):
    captured = capfd.readouterr()
    lines = captured.err.splitlines()
    assert code == 2, captured.err
    assert len(lines) == 1 and "error: " in lines[0], captured.err
    assert "Traceback" not in captured.err
    for word in words:
        assert word in lines[0], (word, lines[0])


def _hostile(tmp_path, result_path, case):
    text = result_path.read_text()
    if case == "deep-nesting":
        return "[" * 100_000 + "]" * 100_000
    if case == "huge-integer":
        return text.replace('"seed": 0', '"seed": ' + "9" * 5000, 1)
    if case == "integer-beyond-float":
        return text.replace('"seed": 0', '"seed": ' + "9" * 400, 1)
    doc = json.loads(text)
    if case == "absurd-rate-limit":
        doc["rate_limit"] = 1e308
    elif case == "absurd-acceleration-limit":
        doc["acceleration_limit"] = 1e-300
    return json.dumps(doc)


HOSTILE = {
    "deep-nesting": ["too deeply"],
    "huge-integer": ["5000 digits"],
    "integer-beyond-float": ["400 digits"],
    "absurd-rate-limit": ["rate_limit", "1e+308"],
    "absurd-acceleration-limit": ["acceleration_limit"],
}


# the replay does not read the limits
CLI_CASES = [(cli, case) for cli in ("figures", "replay") for case in HOSTILE
             if not (cli == "replay" and case.startswith("absurd"))]


@pytest.mark.parametrize(("cli", "case"), CLI_CASES, ids=[f"{a}-{b}" for a, b in CLI_CASES])
def test_hostile_result_is_one_line_and_writes_nothing(cli, case, result_path, tmp_path, capfd):
    path = tmp_path / f"{case}.json"
    path.write_text(_hostile(tmp_path, result_path, case))
    out = tmp_path / ("figs" if cli == "figures" else "page.html")
    _assert_one_line(capfd, _run(cli, path, out), *HOSTILE[case])
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_a_figure_failure_writes_no_figure(result_path, tmp_path, capfd, monkeypatch):
    def half(results, out_dir, **options):
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "fig3_fitness.png").write_bytes(b"half")
        raise ValueError("Image size of 1e9x480 pixels is too large")

    out = tmp_path / "figs"
    out.mkdir()
    (out / "fig3_fitness.png").write_bytes(b"old")
    monkeypatch.setattr(viz.figures, "write_figures", half)
    _assert_one_line(capfd, figures.main([str(result_path), "--out", str(out)]),
                     "cannot draw the figures", "too large")
    assert [p.name for p in out.iterdir()] == ["fig3_fitness.png"]
    assert (out / "fig3_fitness.png").read_bytes() == b"old"


def test_figures_appear_together(result_path, tmp_path, capfd):
    out = tmp_path / "figs"
    assert figures.main([str(result_path), "--out", str(out)]) == 0
    printed = capfd.readouterr().out.split()
    assert printed and sorted(printed) == sorted(str(p) for p in out.iterdir())
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("kind", ["fifo", "symlink", "null-device", "long-name"])
def test_html_only_replaces_a_regular_file(kind, result_path, tmp_path, capfd):
    victim = tmp_path / "victim.html"
    victim.write_text("precious\n")
    if kind == "fifo":
        target = tmp_path / "page.html"
        os.mkfifo(target)
    elif kind == "symlink":
        target = tmp_path / "page.html"
        target.symlink_to(victim)
    elif kind == "null-device":
        target = Path("/dev/null")
    else:
        target = tmp_path / ("x" * 300 + ".html")
    _assert_one_line(capfd, replay.main([str(result_path), "--html", str(target)]),
                     "305 bytes" if kind == "long-name" else str(target))
    assert victim.read_text() == "precious\n"
    if kind == "fifo":
        assert target.is_fifo()
    if kind == "symlink":
        assert target.is_symlink()


def test_urdfdom_messages_do_not_leak(result_path, tmp_path, capfd):
    broken = tmp_path / "broken.urdf"
    broken.write_text(re.sub(r'<child link="[^"]+"/>', '<child link="nolink"/>',
                             PAPER_URDF.read_text(), count=1))
    doc = json.loads(result_path.read_text())
    doc["robot"] = str(broken)
    path = tmp_path / "result.json"
    path.write_text(json.dumps(doc))
    _assert_one_line(capfd, replay.main([str(path), "--html", str(tmp_path / "p.html")]),
                     "nolink")


def test_a_moved_output_folder_replays_with_the_urdf_beside_it(result_path, tmp_path, capfd):
    moved = tmp_path / "moved"
    moved.mkdir()
    doc = json.loads(result_path.read_text())
    doc["robot"] = str(tmp_path / "gone" / "paper_6dof.urdf")  # the recorded file is gone
    (moved / "result.json").write_text(json.dumps(doc))
    page = tmp_path / "page.html"
    code = replay.main([str(moved / "result.json"), "--html", str(page)])
    assert code == 2 and "paper_6dof.urdf" in capfd.readouterr().err
    shutil.copy(PAPER_URDF, moved / "paper_6dof.urdf")
    code = replay.main([str(moved / "result.json"), "--html", str(page)])
    assert code == 0, capfd.readouterr().err
    assert page.stat().st_size > 0


def test_staged_output_error_names_the_target(tmp_path):
    from planner.core.io import staged_output

    with pytest.raises(OutputError) as info:
        with staged_output(tmp_path / "out") as stage:
            raise OutputError(f"cannot write {stage / 'a.png'}: No space left on device")
    assert str(tmp_path / "out" / "a.png") in str(info.value)
