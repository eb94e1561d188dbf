"""Hostile but realistic runs of ``python -m planner.solve`` (issue 18).

Inputs that are not regular files, output paths that cannot hold the output, output that must
appear all together or not at all, a rollout too coarse for its plan, worker caps, and random
valid inputs (F finite or a non-zero exit). The signal tests with real processes are in
``test_signals.py``; the bad URDF, config and number cases in ``test_cli.py``.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import threading
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_cli import PAPER, _snapshot, assert_bad_input, write

import planner.solve.parallel
import viz.plots
from planner.cli.solve import main
from planner.config.assemble import build_problem
from planner.config.files import PAPER_CONFIG
from planner.core.errors import OutputError
from planner.core.io import MAX_INPUT_BYTES, read_bytes, staged_output
from planner.dynamics.rollout import Discretization
from planner.model.robot import load_robot
from planner.solve.parallel import ParallelObjective, max_workers

#: The swarm alone. The runs that plan add a --config (:data:`PAPER_ARGS` when they need none
#: of their own): the default method's attitude stage would take minutes after one generation.
FAST = ["--generations", "1", "--optimizer", "pso", "--workers", "1", "--no-polish"]
#: The paper's method.
PAPER_ARGS = ["--config", str(PAPER_CONFIG)]


def _leftovers(folder: Path):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*.tmp"))


# --- inputs -----------------------------------------------------------------------------------

@pytest.mark.parametrize("flag", ["--robot", "--config"])
@pytest.mark.parametrize("kind", ["zero-device", "fifo"])
def test_input_must_be_a_regular_file(flag, kind, tmp_path, capfd):
    if kind == "zero-device":
        path = Path("/dev/zero")
        if not path.exists():
            pytest.skip("no /dev/zero")
    else:
        path = tmp_path / "pipe"
        os.mkfifo(path)  # nobody writes: opening it for reading would block
    assert_bad_input(capfd, [flag, str(path)], tmp_path / "out", str(path),
                     "not a regular file")


def test_input_size_is_bounded(tmp_path, capfd):
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:  # sparse: no disk used
        fh.truncate(MAX_INPUT_BYTES + 1)
    assert_bad_input(capfd, ["--config", str(big)], tmp_path / "out", str(big), "MiB")


def test_read_bytes_reads_a_regular_file_whole(tmp_path):
    data = os.urandom(5000)
    (tmp_path / "f").write_bytes(data)
    assert read_bytes(tmp_path / "f", "file") == data


# --- output paths, checked before the search -----------------------------------------------

def test_empty_out_is_refused(tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    code = main([*FAST, *PAPER_ARGS, "--out", "", "--quiet"])
    err = capfd.readouterr().err
    assert code == 2 and err.splitlines() == [err.strip()] and "empty" in err
    assert _snapshot(tmp_path) == before, "--out '' wrote into the current folder"


def test_dangling_symlink_out_is_refused(tmp_path, capfd):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "gone")
    assert_bad_input(capfd, [*FAST], link, "dangling symlink")
    assert not (tmp_path / "gone").exists()


@pytest.mark.parametrize("where", ["folder", "parent"])
def test_names_over_255_bytes_are_refused(where, tmp_path, capfd):
    long = "é" * 128  # 256 bytes in UTF-8
    out = tmp_path / long if where == "folder" else tmp_path / long / "out"
    code = main([*FAST, *PAPER_ARGS, "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 2 and err.splitlines() == [err.strip()]
    assert "256 bytes" in err and "Traceback" not in err


@pytest.mark.parametrize("kind", ["symlink", "fifo", "folder"])
def test_only_regular_files_are_replaced(kind, tmp_path, capfd):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "elsewhere.json"
    victim.write_text("precious\n")
    if kind == "symlink":
        (out / "result.json").symlink_to(victim)
    elif kind == "fifo":
        os.mkfifo(out / "result.json")
    else:
        (out / "result.json").mkdir()
    assert_bad_input(capfd, FAST, out, "result.json")
    assert victim.read_text() == "precious\n"


def test_a_file_named_figures_is_refused_before_the_search(tmp_path, capfd):
    out = tmp_path / "out"
    out.mkdir()
    write(out / "result.json", '{"from": "an earlier run"}\n')
    write(out / "figures", "not a folder\n")
    assert_bad_input(capfd, [*FAST, "--plots"], out, "figures", "not a folder")


# --- all-or-nothing output ---------------------------------------------------------------

def _failing_figures(results, out_dir):
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "fig3_fitness.png").write_bytes(b"\x89PNG half")
    raise OutputError(f"cannot write {out_dir / 'fig4.png'}: No space left on device")


@pytest.mark.parametrize("existing", [True, False], ids=["existing-out", "new-out"])
def test_a_figure_failure_leaves_the_old_output_intact(existing, tmp_path, capfd, monkeypatch):
    out = tmp_path / "out"
    if existing:
        out.mkdir()
        write(out / "result.json", '{"from": "an earlier run"}\n')
        (out / "figures").mkdir()
        (out / "figures" / "fig3_fitness.png").write_bytes(b"old figure")
    before = _snapshot(out)
    monkeypatch.setattr(viz.plots, "write_figures", _failing_figures)
    code = main([*FAST, *PAPER_ARGS, "--plots", "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 2, err
    assert err.splitlines() == [err.strip()] and "No space left on device" in err
    assert str(out) in err and ".tmp" not in err  # the file as the user knows it
    assert _snapshot(out) == before
    assert _leftovers(tmp_path) == []


def test_a_move_failure_leaves_a_new_out_absent(tmp_path, monkeypatch):
    out = tmp_path / "a" / "b" / "out"

    def full_disk(*args):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(planner.core.io.os, "rename", full_disk)
    with pytest.raises(OutputError, match="No space left"):
        with staged_output(out) as stage:
            (stage / "result.json").write_text("{}")
    assert list(tmp_path.iterdir()) == [], "empty folders were left behind"


def test_staged_output_keeps_unrelated_files_and_replaces_ours(tmp_path):
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    write(out / "notes.txt", "mine\n")
    write(out / "result.json", "old\n")
    write(out / "figures" / "old.png", "old figure\n")
    with staged_output(out) as stage:
        write(stage / "result.json", "new\n")
        (stage / "figures").mkdir()
        write(stage / "figures" / "new.png", "new figure\n")
    assert _snapshot(out) == {"figures": None, "figures/new.png": b"new figure\n",
                              "figures/old.png": b"old figure\n", "notes.txt": b"mine\n",
                              "result.json": b"new\n"}


def test_interrupt_while_staging_changes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    write(out / "result.json", "old\n")
    with pytest.raises(KeyboardInterrupt):
        with staged_output(out) as stage:
            write(stage / "result.json", "new\n")
            raise KeyboardInterrupt
    assert _snapshot(out) == {"result.json": b"old\n"}


# --- successful runs: no warnings, resolved config paths, coarse rollouts flagged -----------

def test_successful_run_is_silent_and_stores_resolved_config(tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "c.toml", "[rollout]\nsteps = 28\n")
    code = main([*FAST, "--config", "c.toml", "--out", "out", "--quiet"])
    captured = capfd.readouterr()
    assert code == 0 and captured.err == "" and captured.out == ""
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    assert doc["config_files"] == [PAPER.sources[0], str(tmp_path / "c.toml")]
    assert all(Path(p).is_absolute() for p in doc["config_files"])


@pytest.fixture(scope="module")
def paper_plan_coefficients(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "out"
    assert main(["--config", str(PAPER_CONFIG), "--generations", "5", "--workers", "1", "--out",
                 str(out), "--quiet"]) == 0
    return json.loads((out / "result.json").read_text())["coefficients"]


def test_too_coarse_rollout_is_flagged_with_its_error(paper_plan_coefficients, tmp_path, capfd):
    # paper reach: Theta_d fixed, so the coarse rollout changes F only (with exact reach it
    # also moves where the plan ends, and the miss is flagged too)
    config = write(tmp_path / "coarse.toml", "[rollout]\nsteps = 1\n[task]\nreach = \"paper\"\n")
    out = tmp_path / "out"
    code = main(["--config", str(config), "--coefficients",
                 *map(str, paper_plan_coefficients), "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 3, err
    lines = err.splitlines()
    assert all(line.startswith("warning: ") for line in lines)
    coarse = [line for line in lines if "too coarse" in line]
    assert len(coarse) == 1
    doc = json.loads((out / "result.json").read_text())
    assert doc["warnings"] == [line[len("warning: "):] for line in lines]
    # independently: the default resolution gives a clearly different F for the same plan
    # than the search's own rollout at steps = 1 (the one the warning names)
    robot = load_robot(PAPER.robot, PAPER.ee_frame)
    x = np.array(doc["coefficients_normalized"])[None]
    f_fine, f_coarse = (build_problem(robot, dataclasses.replace(PAPER.task, reach="paper"),
                                      discretization=Discretization(steps=n)).fitness(x)[0]
                        for n in (112, 1))
    assert abs(f_coarse - f_fine) > 0.05 * f_fine
    assert f"F = {f_coarse:.4g}" in coarse[0] and "with 4 steps" in coarse[0]
    # what is reported comes from the converged rollout, whatever the search's resolution
    assert doc["first_motion"]["fitness"] == pytest.approx(f_fine, rel=1e-9)


def test_default_resolution_is_not_flagged(paper_plan_coefficients, tmp_path, capfd):
    code = main(["--coefficients", *map(str, paper_plan_coefficients),
                 "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 0 and capfd.readouterr().err == ""


# --- random valid inputs: F is finite or the run says why not ----------------------------------

@pytest.mark.slow
@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(duration=st.floats(1e-3, 1e4), bound=st.floats(0.1, 50.0),
       steps=st.integers(1, 40), scale=st.floats(-8.0, 8.0),
       weights=st.lists(st.floats(1e-6, 1e3), min_size=4, max_size=4),
       unit=st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12))
def test_random_valid_inputs_give_finite_f_or_a_non_zero_exit(
        duration, bound, steps, scale, weights, unit, tmp_path_factory, capfd):
    folder = tmp_path_factory.mktemp("prop")
    k = dict(zip(("K_q", "K_p", "K_rate", "K_acc"), weights))
    config = write(folder / "c.toml", (
        f"[task]\nduration = {duration!r}\n[search]\nbound = {bound!r}\n"
        f"[rollout]\nsteps = {steps}\n[objective]\n"
        + "".join(f"{name} = {value!r}\n" for name, value in k.items())))
    # coefficients a_ik = u * bound * 10^scale / t_f^k: from inside the box to far outside it
    a = [u * bound * 10.0 ** scale / duration ** (6 + i % 2) for i, u in enumerate(unit)]
    out = folder / "out"
    code = main(["--config", str(config), "--coefficients", *map(repr, a),
                 "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert "Traceback" not in err
    assert code in (0, 2, 3), err
    if code == 0:
        doc = json.loads((out / "result.json").read_text())
        assert np.isfinite(doc["fitness"]) and err == ""
    if code == 2:
        assert err.splitlines() == [err.strip()] and err.startswith("error: ")
        assert not out.exists()


# --- workers -----------------------------------------------------------------------------------

def test_worker_cap_follows_cores_and_the_open_file_limit(monkeypatch):
    import resource

    monkeypatch.setattr(planner.solve.parallel, "default_workers", lambda: 64)
    monkeypatch.setattr(resource, "getrlimit", lambda which: (512, 4096))
    assert max_workers() == (512 - planner.solve.parallel.RESERVED_FDS) // 3 < 64 * 4
    monkeypatch.setattr(resource, "getrlimit", lambda which: (10 ** 6, 10 ** 6))
    assert max_workers() == 64 * planner.solve.parallel.WORKERS_PER_CORE
    with pytest.raises(ValueError, match="at most"):
        ParallelObjective(np.sum, max_workers() + 1)


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:"):
            inodes.add(target)
    return inodes


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="needs Linux /proc")
def test_workers_hold_no_end_of_the_main_process(tmp_path):
    from planner.solve.parallel import MIN_CHUNK_ROWS

    with ParallelObjective(_row_sums, 3) as objective:
        # rows for every worker: their replies prove they have started (and closed those ends)
        assert np.allclose(objective(np.ones((3 * MIN_CHUNK_ROWS, 2))), 2.0)
        ours = {f"socket:[{os.fstat(c.fileno()).st_ino}]" for c in objective._conns}
        for proc in objective._procs:
            held = _socket_inodes(proc.pid)
            assert held, "a worker without its pipe end"
            assert not held & ours, "a worker holds an end of the main process's pipes"


def _row_sums(x):
    return np.asarray(x).sum(axis=1)


def _pids(x):
    return np.full(len(x), float(os.getpid()))


def test_the_calling_process_evaluates_a_chunk_and_small_batches_alone():
    from planner.solve.parallel import MIN_CHUNK_ROWS

    with ParallelObjective(_pids, 3) as pool:
        workers = {p.pid for p in pool._procs}
        assert len(workers) == 2
        many = pool(np.zeros((3 * MIN_CHUNK_ROWS, 2)))
        assert set(many[:MIN_CHUNK_ROWS]) == {os.getpid()}  # the first chunk: here
        assert set(many[MIN_CHUNK_ROWS:].astype(int)) == workers
        two = pool(np.zeros((2 * MIN_CHUNK_ROWS, 2)))  # two chunks: here and one worker
        assert len(set(two)) == 2 and os.getpid() in set(two)
        few = pool(np.zeros((2 * MIN_CHUNK_ROWS - 1, 2)))  # too few to split
        assert set(few) == {os.getpid()}


@pytest.mark.slow
def test_sigint_while_saving_keeps_the_whole_output(tmp_path, capfd, monkeypatch):
    import signal

    real = viz.plots.write_figures

    def interrupted_figures(results, out_dir):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the figures are drawn
        return real(results, out_dir)

    monkeypatch.setattr(viz.plots, "write_figures", interrupted_figures)
    out = tmp_path / "out"
    code = main([*FAST, *PAPER_ARGS, "--plots", "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 130 and "Traceback" not in err
    assert err.splitlines() == [f"interrupted (SIGINT): the plan was complete and was saved "
                                f"whole in {out / 'result.json'}"]
    doc = json.loads((out / "result.json").read_text())
    assert doc["interrupted"] is False and np.isfinite(doc["fitness"])
    assert sorted(p.name for p in (out / "figures").iterdir())  # the figures are there too
    assert _leftovers(tmp_path) == []


def test_a_pool_never_closed_does_not_hang_the_interpreter_exit(tmp_path):
    import subprocess
    import sys

    script = ("import numpy as np\n"
              "from planner.solve.parallel import ParallelObjective\n"
              "pool = ParallelObjective(np.sum, 2).__enter__()\n"
              "print(sorted(p.pid for p in pool._procs), flush=True)\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    pids = json.loads(proc.stdout)
    assert len(pids) == 1  # workers = 2: this process and one worker
    for pid in pids:
        assert not os.path.exists(f"/proc/{pid}/status") or "State:\tZ" in open(
            f"/proc/{pid}/status").read()


def test_a_non_finite_plan_never_exits_0(tmp_path, capfd, monkeypatch):
    # Every known way to a non-finite F is refused at the input; this guards the ones unknown.
    import planner.results.pipeline

    real = planner.results.pipeline.result_document

    def diverged(*args, **kwargs):
        doc = real(*args, **kwargs)
        doc["fitness"] = float("nan")
        return doc

    monkeypatch.setattr(planner.results.pipeline, "result_document", diverged)
    out = tmp_path / "out"
    out.mkdir()
    write(out / "result.json", "old\n")
    code = main([*FAST, *PAPER_ARGS, "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 2 and err.splitlines() == [err.strip()] and "not finite" in err
    assert _snapshot(out) == {"result.json": b"old\n"}


def test_ctrl_c_while_the_workers_stop_keeps_the_finished_search(monkeypatch):
    from planner.solve.plan import optimize

    robot = load_robot(PAPER.robot, PAPER.ee_frame)
    problem = build_problem(robot, PAPER.task, discretization=Discretization(steps=4))
    real_close = ParallelObjective.close
    calls = []

    def interrupted_close(self, terminate=False):
        calls.append(terminate)
        if len(calls) == 1:
            raise KeyboardInterrupt  # the first signal lands just after the search ended
        return real_close(self, terminate)

    monkeypatch.setattr(ParallelObjective, "close", interrupted_close)
    plan = optimize(problem, "pso", seed=0, generations=2, workers=2, polish_evaluations=0,
                    refine=False)
    assert calls == [False, True]
    assert not plan.interrupted and plan.optimization.generations == 2
    assert np.isfinite(plan.optimization.fun)


def test_a_signal_while_workers_start_is_delivered_after_not_lost(monkeypatch):
    # SIGTERM arriving while the pool forks its workers: held back (the workers must not get
    # it before they ignore it), then delivered here, so the command line still stops (143);
    # it used to be discarded (SIG_IGN), and the run went on to exit 0
    import multiprocessing.context
    import signal

    from planner.solve.parallel import ParallelObjective

    received = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: received.append(signum))
    start = multiprocessing.context.ForkProcess.start

    def start_during_a_signal(self):
        # to the main thread, whose mask holds it: a process-directed signal may be taken by
        # another thread of the test process (whose mask does not), and run the handler at once
        signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
        assert received == []  # held back while the worker starts
        start(self)

    monkeypatch.setattr(multiprocessing.context.ForkProcess, "start", start_during_a_signal)
    try:
        with ParallelObjective(_row_sums, 2) as pool:
            assert received == [signal.SIGTERM]  # delivered once the workers were started
            worker = pool._procs[0]
            assert worker.is_alive()
            os.kill(worker.pid, signal.SIGTERM)  # which the workers ignore
            np.testing.assert_array_equal(pool(np.ones((40, 3))), np.full(40, 3.0))
    finally:
        signal.signal(signal.SIGTERM, previous)
