"""Command line: ``python -m planner.sweep`` plans every target of a grid, on Dask.

Each point is one full plan through the pipeline the command line runs
(:func:`planner.config.assemble.run_from_settings` with the point's target, then
:func:`planner.results.pipeline.run_plan` on one core) with the sweep's settings and the point's
seed (:func:`planner.sweep.grid.point_seed`); the same point reruns alone
with ``python -m planner.solve --config C --target X Y Z --seed S [--generations G]``.

The points run on a Dask ``LocalCluster`` (``--workers`` processes, one thread each) or on an
existing cluster (``--scheduler tcp://HOST:PORT``; its workers need this package and the robot's
files). Dask schedules, retries a point whose worker died and reports failures; this process
writes each row as its plan finishes (:mod:`planner.sweep.rows`), so rerunning the same command
resumes, and a tqdm bar shows the points done and the time left. When every point has run (also
when the same command finds them all done) it draws ``OUT/map.png`` (:mod:`viz.sweep_map`,
found by entry point: :mod:`planner.cli.hooks`).
Exit codes: 0 done, 2 bad input (one ``error:`` line, nothing written), 3 some points failed or
the map could not be written (one ``warning:`` line; rerun to retry), 130/143/129 interrupted
by SIGINT/SIGTERM/SIGHUP (finished rows kept, no map: ``python -m viz.map OUT`` draws the
rows there).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
import threading
import time
from pathlib import Path

from planner.cli.hooks import figure_writer
from planner.cli.interrupts import SIGNALS, signals_deferred
from planner.cli.solve import int_arg
from planner.config.assemble import robot_from_settings, run_from_settings
from planner.config.files import STANDARD_ROBOTS, load_settings
from planner.config.run import check_optimizer
from planner.core.errors import OutputError, PlannerError, UnreachableTargetError
from planner.core.io import atomic_write_text, check_output_dir, check_path_names
from planner.model.mount import composed_urdf_name
from planner.optimizers import OPTIMIZERS
from planner.results.pipeline import run_plan
from planner.solve.parallel import max_workers, resolved_workers
from planner.sweep.grid import GRID_SYNTAX, parse_grid, point_seed
from planner.sweep.rows import SweepStore, row_from_document, sweep_manifest, unreachable_row

EXIT_BAD_INPUT, EXIT_FLAGGED, EXIT_INTERRUPTED, EXIT_TERMINATED = 2, 3, 130, 143
#: Times Dask reruns a point whose plan raised (a dead worker is Dask's allowed-failures).
RETRIES = 2
#: Longest wait for a ``--scheduler`` to answer [s].
SCHEDULER_TIMEOUT = 5.0


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise PlannerError(f"{message} (see --help)")


class _Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (its number the argument), handled as Ctrl-C (exit 128 + signum)."""


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``python -m planner.sweep``."""
    p = _Parser(prog="python -m planner.sweep", description=__doc__.splitlines()[0])
    p.add_argument("--config", metavar="FILE", help="TOML config layered over configs/paper.toml "
                   "(default: configs/default.toml over it)")
    p.add_argument("--robot", metavar="URDF|ur5|panda", help="robot URDF or standard arm")
    p.add_argument("--grid", required=True, metavar="SPEC", help=f"targets: {GRID_SYNTAX}")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep folder (resumed if it "
                   "holds the same sweep)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. "
                   "tcp://HOST:8786 (default: a local cluster)")
    p.add_argument("--workers", help="local worker processes (default: all cores)")
    p.add_argument("--generations", help="generation budget of every plan (default: the "
                   "config's or the paper's)")
    p.add_argument("--seed", help="sweep seed; each point's seed derives from it (default: the "
                   "config's)")
    return p


def _worker_address() -> str | None:
    from distributed import get_worker

    try:
        return get_worker().address
    except ValueError:  # called outside a worker (a direct call)
        return None


def plan_point(settings, point: int, target, seed: int, generations) -> dict:
    """Plan one target and return its row (this is what a Dask worker runs).

    Parameters
    ----------
    settings : Settings
        The sweep's settings (:func:`planner.config.files.load_settings`).
    point : int
        Index of the target in the grid.
    target : sequence of 3 float
        Target position, inertial frame [m].
    seed : int
        Optimizer seed of this point.
    generations : int or None
        Generation budget; None for the config's.
    """
    start = time.perf_counter()
    ids = {"point": point, "target": target, "seed": seed}
    try:
        result = point_result(settings, target, seed, generations)
    except UnreachableTargetError as exc:
        return unreachable_row(**ids, wall_s=time.perf_counter() - start,
                               worker=_worker_address(), error=str(exc))
    return row_from_document(result.document, **ids, wall_s=time.perf_counter() - start,
                             worker=_worker_address())


def point_result(settings, target, seed: int, generations):
    """The plan of one point (:class:`planner.results.pipeline.PlanResult`), as a row's.

    Its document is the ``result.json`` that ``python -m planner.solve --config C --target X Y
    Z --seed S`` writes; raises :class:`UnreachableTargetError` if no joint angles reach it.
    """
    problem, options, files = run_from_settings(
        settings, target_position=[float(v) for v in target])
    return run_plan(problem, options.overridden(seed=seed, generations=generations, workers=1),
                    config_files=files)


def _ignore_sigint(dask_worker=None) -> None:
    """A local worker ignores SIGINT and SIGHUP: they are for the sweep (which stops it)."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            if signum != signal.SIGTERM:
                signal.signal(signum, signal.SIG_IGN)


def check_scheduler(address: str, timeout: float | None = None) -> None:
    """Check that ``address`` is a Dask scheduler answering within ``timeout`` [s].

    The scheduler is asked its identity over Dask's own protocol, the whole exchange bounded in
    time: a server that never answers, answers garbage (Dask would read a frame length of
    exabytes from it) or is not a scheduler is one :class:`PlannerError`, not a hang, a
    ``MemoryError`` or a traceback. ``tls://`` needs the TLS settings of Dask's configuration
    (``distributed.comm.tls``).
    """
    import asyncio

    from distributed.comm import connect
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.security import Security

    timeout = SCHEDULER_TIMEOUT if timeout is None else timeout

    def refuse(why: str):
        return PlannerError(f"cannot connect to the Dask scheduler {address}: {why}")

    try:
        scheme, location = parse_address(address)
        parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise refuse(f"not an address tcp://HOST:PORT ({' '.join(str(exc).split())})") \
            from None
    if scheme not in ("tcp", "tls"):
        raise refuse(f"{scheme}:// is not supported; give tcp://HOST:PORT or tls://HOST:PORT")
    try:
        arguments = Security().get_connection_args("client")
    except (OSError, TypeError, ValueError) as exc:
        raise refuse(f"Dask's TLS settings cannot be read ({exc})") from None
    if scheme == "tls" and arguments.get("ssl_context") is None:
        raise refuse("tls:// needs the certificates of Dask's configuration "
                     "(distributed.comm.tls.client.cert, ...); none is set")

    async def identity():
        comm = await connect(address, timeout=timeout, deserialize=False, **arguments)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded():
        return await asyncio.wait_for(identity(), timeout)

    try:
        reply = asyncio.run(bounded())
    except (TimeoutError, asyncio.TimeoutError):
        raise refuse(f"no Dask answer within {timeout:g} s") from None
    except Exception as exc:  # noqa: BLE001 - garbage on the wire: Dask raises anything
        detail = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise refuse(f"{detail} (is it a Dask scheduler?)") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise refuse("the server there is not a Dask scheduler")


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int):
    """A ``distributed.Client`` on ``scheduler`` or on a new local cluster (closed on exit)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        check_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT:g}s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise PlannerError(f"cannot connect to the Dask scheduler {scheduler}: "
                               f"{' '.join(str(exc).split())}") from None
        with client:
            yield client
        return
    with signals_deferred() as received:  # a signal here is acted on once the cluster is up
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.CRITICAL)
        try:
            client = Client(cluster)
            client.register_worker_callbacks(_ignore_sigint)  # also for restarted workers
        except BaseException:
            cluster.close(timeout=10)
            raise
    try:
        with client:
            if received:
                other = [sig for sig in received if sig != signal.SIGINT]
                raise _Terminated(other[0]) if other else KeyboardInterrupt
            yield client
    finally:
        cluster.close(timeout=10)


def run_points(client, settings, grid, pending, seeds, generations, store, progress) -> list:
    """Submit the ``pending`` points and write each row as it finishes; return the failures."""
    from distributed import as_completed

    futures = {client.submit(plan_point, settings, i, tuple(map(float, grid.targets[i])),
                             seeds[i], generations, retries=RETRIES, pure=False): i
               for i in pending}
    failures = []
    for future in as_completed(futures):
        try:
            row = future.result()
        except Exception as exc:  # noqa: BLE001 - reported per point, the others go on
            failures.append((futures[future], f"{type(exc).__name__}: {exc}"))
        else:
            store.write(row)
        progress.update()
    return failures


def _resolved_generations(settings, generations):
    if generations is not None:
        return generations
    if settings.optimizer.generations is not None:
        return settings.optimizer.generations
    return OPTIMIZERS[settings.optimizer.name].params().generations


def _validate(settings, grid) -> list:
    """Fail on bad settings before anything runs; return the robot's joint names."""
    check_optimizer(settings.optimizer.name, "[optimizer] name")
    robot = robot_from_settings(settings)
    try:
        run_from_settings(settings, robot, target_position=list(grid.targets[0]))
    except UnreachableTargetError:
        pass  # an unreachable point is data
    return list(robot.joint_names)


def _urdf_path(settings, out: Path) -> str:
    """The URDF the pictures draw: the configured file, or a standard arm composed into OUT."""
    if settings.robot not in STANDARD_ROBOTS:
        return settings.robot
    return str((out / composed_urdf_name(settings.robot)).resolve())


def _write_robot(settings, urdf: str) -> None:
    """Write a standard arm's composed URDF to ``urdf`` (a URDF file is used where it is)."""
    if settings.robot in STANDARD_ROBOTS and not Path(urdf).is_file():
        atomic_write_text(urdf, robot_from_settings(settings).urdf_text)


def _m(value) -> str:
    """A coordinate [m] for a message (a linspace's -5.6e-17 is 0)."""
    return f"{round(float(value), 9) + 0.0:.4g}"


def _summary(rows, out, total: int) -> str:
    reached = rows[rows["reached"]]
    lines = [f"{len(rows)} of {total} points in {out / 'rows'} "
             f"({len(rows) - len(reached)} unreachable)"]
    if len(reached):
        best = reached.loc[reached["attitude_final_deg"].idxmin()]
        lines.append(f"least base attitude change {best['attitude_final_deg']:.4g} deg at target "
                     f"({_m(best['x'])}, {_m(best['y'])}, {_m(best['z'])}) m (point "
                     f"{int(best['point'])}, seed {int(best['seed'])}, F {best['F']:.4g})")
    return "\n".join(lines)


def _finish(store, manifest: dict, targets) -> str | None:
    """Print the summary and write ``OUT/map.png`` of the finished rows (if any).

    Returns the reason the map is missing (the rows are kept), or None.
    """
    rows = store.read(targets=targets)
    print(_summary(rows, store.out, len(targets)))
    if rows.empty:
        return None
    try:
        path = figure_writer("sweep")(manifest, rows, store.out / "map.png")
    except PlannerError as exc:  # the rows are written: a flag, not bad input (OutputError too)
        return f"no map ({exc}); draw it with python -m viz.map {store.out}"
    print(f"map: {path}; the scene: python -m viz.replay {store.out} --html map.html")
    return None


def run(argv=None) -> int:
    """Run the command line; return the exit code."""
    args = build_parser().parse_args(argv)
    grid = parse_grid(args.grid)
    settings = load_settings(args.config, args.robot)
    seed = (int_arg("seed", args.seed, 0) if args.seed is not None
            else settings.optimizer.seed)
    generations = (int_arg("generations", args.generations, 0)
                   if args.generations is not None else None)
    if args.scheduler is not None and args.workers is not None:
        raise PlannerError("--workers sets up a local cluster; with --scheduler the cluster's "
                           "own workers run the points")
    workers = resolved_workers(None if args.workers is None
                               else int_arg("workers", args.workers, 1))
    if workers > max_workers():  # as planner.solve: a few per core, within the open-file limit
        raise PlannerError(f"--workers {workers} is more than this machine can run: at most "
                           f"{max_workers()} (4 per core, within the open-file limit)")
    check_path_names(args.out, "--out folder")  # a name too long is one line, not OSError
    joint_names = _validate(settings, grid)
    store = SweepStore(args.out)
    if store.out.exists() and not store.out.is_dir():
        raise OutputError(f"output path {store.out} is a file, not a folder: choose another --out")
    manifest = sweep_manifest(grid, settings, _resolved_generations(settings, generations), seed)
    manifest.update(urdf=_urdf_path(settings, store.out), joint_names=joint_names)
    store.check(manifest)
    done = set(store.read(targets=grid.targets)["point"])  # tampered rows refused before work
    seeds = [point_seed(seed, t) for t in grid.targets]
    pending = [i for i in range(len(grid)) if i not in done]
    if not pending:
        return _flag(_finish(store, manifest, grid.targets), [], len(grid))
    check_output_dir(store.out, ["rows/"])  # writable, before the cluster starts
    from tqdm import tqdm

    with dask_client(args.scheduler, workers) as client:
        store.create(manifest)
        _write_robot(settings, manifest["urdf"])
        with tqdm(total=len(grid), initial=len(grid) - len(pending), unit="plan",
                  desc="sweep", smoothing=0.1) as progress:
            failures = run_points(client, settings, grid, pending, seeds, generations, store,
                                  progress)
    return _flag(_finish(store, manifest, grid.targets), failures, len(grid))


def _flag(no_map: str | None, failures: list, total: int) -> int:
    """The exit code; failed points or a missing map are one ``warning:`` line (exit 3)."""
    reasons = [] if no_map is None else [no_map]
    if failures:
        point, message = failures[0]
        reasons.insert(0, f"{len(failures)} of {total} points failed (point {point}: "
                          f"{' '.join(message.split())}); rerun the same command to retry them")
    if not reasons:
        return 0
    print(f"warning: {'; '.join(reasons)}", file=sys.stderr)
    return EXIT_FLAGGED


def main(argv=None) -> int:
    """Entry point: bad input is one ``error:`` line and exit 2; a signal keeps the rows.

    Ctrl-C exits 130, SIGTERM 143 and SIGHUP (the terminal closed) 129.
    """
    others = [sig for sig in SIGNALS if sig != signal.SIGINT]
    previous = {sig: signal.signal(sig, _raise_terminated) for sig in others}
    try:
        return run(argv)
    except PlannerError as exc:
        print(f"error: {' '.join(str(exc).split()) or type(exc).__name__}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        print("interrupted: finished rows are kept; rerun the same command to resume",
              file=sys.stderr)
        if isinstance(exc, _Terminated):
            return 128 + (exc.args[0] if exc.args else signal.SIGTERM)
        return EXIT_INTERRUPTED
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _raise_terminated(signum, frame):
    raise _Terminated(signum)


if __name__ == "__main__":
    sys.exit(main())
