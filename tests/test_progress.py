"""Tests of planner.cli.progress and of the progress the command line writes."""

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner.cli.progress import Progress
from planner.optimizers import GenerationInfo

ROOT = Path(__file__).resolve().parents[1]


class Terminal(io.StringIO):
    def isatty(self):
        return True


def info(generation):
    return GenerationInfo(generation=generation, evaluations=40 * (generation + 1),
                          best_f=100.0 / (generation + 1), swarm_best_f=np.zeros(6))


def run_stages(progress, generations=50):
    progress.on_stage("search", generations)
    for g in range(generations + 1):
        assert progress.on_generation(info(g)) is False  # the bars never stop a search
    for spent in range(0, 300, 13):
        progress.on_polish(spent, 2000)
    progress.on_stage("correction")
    progress.on_end()


def test_log_file_gets_plain_lines_throttled_by_the_interval():
    log = io.StringIO()
    run_stages(Progress(stream=log, interval=3600.0))
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    # per stage: the line at its start and the line at its end, nothing between
    assert [line.split(":")[0] for line in lines] == ["search", "search", "polish", "polish",
                                                      "correction", "correction"]
    assert "50/50" in lines[1] and "best F 1.96078" in lines[1]
    assert "299/2000" in lines[3]
    assert lines[5].startswith("correction: 00:0")


def test_log_file_without_throttling_gets_every_update():
    log = io.StringIO()
    run_stages(Progress(stream=log, interval=0.0))
    lines = log.getvalue().splitlines()
    assert sum(line.startswith("search") for line in lines) >= 51


def test_terminal_gets_a_live_bar():
    term = Terminal()
    run_stages(Progress(stream=term))
    assert "\r" in term.getvalue() and "50/50" in term.getvalue()


def test_disabled_writes_nothing():
    log = io.StringIO()
    run_stages(Progress(enabled=False, stream=log))
    assert log.getvalue() == ""


@pytest.mark.slow
@pytest.mark.parametrize("quiet", [False, True])
def test_cli_progress_in_a_log_file(tmp_path, quiet):
    """Redirected stderr (not a terminal): every stage leaves a line; --quiet leaves none."""
    cmd = [sys.executable, "-m", "planner.solve", "--generations", "3", "--workers", "1",
           "--out", str(tmp_path / "out")] + (["--quiet"] if quiet else [])
    with open(tmp_path / "err.log", "w") as err:
        done = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=err, text=True,
                              timeout=300)
    assert done.returncode == 0
    log = (tmp_path / "err.log").read_text()
    if quiet:
        assert log == "" and done.stdout == ""
        return
    assert "\r" not in log
    stages = [line.split(":")[0] for line in log.splitlines()]
    assert stages[0] == "search" and stages[-1] == "result" and "refine" in stages
    assert any("3/3" in line for line in log.splitlines() if line.startswith("search"))


@pytest.mark.slow
def test_cli_progress_of_paper_reach_shows_polish_and_correction(tmp_path):
    config = tmp_path / "paper.toml"
    config.write_text('[task]\nreach = "paper"\n')
    cmd = [sys.executable, "-m", "planner.solve", "--config", str(config), "--generations", "2",
           "--workers", "1", "--out", str(tmp_path / "out")]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    stages = [line.split(":")[0] for line in done.stderr.splitlines()]
    assert stages == ["search", "search", "polish", "polish", "correction", "correction"]
