"""A staging folder left by a run killed while saving is removed by the next run's save."""

from __future__ import annotations

import os
import subprocess
import time

import pytest

from planner.core.io import STALE_STAGE_S, staged_output


@pytest.fixture(scope="module")
def dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def _stage(folder, name, age_s):
    stage = folder / name
    stage.mkdir()
    (stage / "result.json").write_text("{}")
    then = time.time() - age_s
    os.utime(stage, (then, then))
    return stage


def test_an_old_stage_of_a_dead_run_is_removed_and_no_other(tmp_path, dead_pid):
    out = tmp_path / "out"
    out.mkdir()
    old = STALE_STAGE_S + 60
    stale = _stage(out, f".staging-{dead_pid}-ab12cd34.tmp", old)
    recent = _stage(out, f".staging-{dead_pid}-ef56gh78.tmp", 0)  # maybe another namespace's
    alive = _stage(out, f".staging-{os.getpid()}-ij90kl12.tmp", old)  # a live process's
    foreign = _stage(out, ".staging-notapid.tmp", old)  # not a name this module gives
    with staged_output(out) as stage:
        (stage / "result.json").write_text("{}")
    assert not stale.exists()
    assert recent.exists() and alive.exists() and foreign.exists()
    assert (out / "result.json").is_file()


def test_a_new_target_cleans_its_own_stale_stage_beside_it(tmp_path, dead_pid):
    stale = _stage(tmp_path, f".out-{dead_pid}-ab12cd34.tmp", STALE_STAGE_S + 60)
    other = _stage(tmp_path, f".other-{dead_pid}-ab12cd34.tmp", STALE_STAGE_S + 60)
    with staged_output(tmp_path / "out") as stage:
        (stage / "result.json").write_text("{}")
    assert not stale.exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "out"]


def test_a_long_target_name_still_stages(tmp_path):
    out = tmp_path / ("n" * 250)  # the stage's name keeps only the first characters
    with staged_output(out) as stage:
        assert len(stage.name) < 100
        (stage / "a").write_text("x")
    assert (out / "a").is_file()
