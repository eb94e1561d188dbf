"""Cost per joint state and accuracy of the rollout engines: ``python -m bench.rollout``.

Cost (one run, engines interleaved round by round, best and median of the rounds):

- the per-step loop :func:`planner.dynamics.reference.rollout_stepwise` (one
``computeCentroidalMap``, one
  6x6 solve and one ``pin.integrate`` per step, for one trajectory at a time);
- the batched engine :func:`planner.dynamics.rollout.rollout` on a generation of particles, F on
that
  accurate rollout (``problem.fitness``: rollout plus every term of F, the clearance included)
  and F as the swarm ranks it (``problem.objective``, on the coarser ranking rollout);
- the bare ``pin.computeCentroidalMap`` calls on prepared configurations: the floor for any engine
  that gets the coupling from Pinocchio one joint state at a time, and the grouped floor (the
  same calls on the model of ``GROUP_SIZE`` copies the engine uses).

Then the batched engine stage by stage (where its time goes), and the accuracy table: the error of
the final base pose against DOP853 (rtol 1e-11) over samples across the search box, for Magnus 4
and 6 and the per-step loop at several resolutions, with the CoM drift along the rollout.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
from itertools import repeat

import numpy as np
import pinocchio as pin

from planner import lie
from planner import rollout as rollout_module
from planner.core.lie import quaternion_xyzw_to_rotation, rotation_to_quaternion_wxyz
from planner.dynamics.grouped import GROUP_SIZE, grouped_maps, grouped_model, grouped_twists
from planner.dynamics.reference import rollout_stepwise
from planner.dynamics.rollout import Discretization, rollout
from planner.dynamics.rollout_kernel import integrate
from planner.model.coupling import identity_base_configurations
from planner.model.momentum import system_momentum

from .common import (
    attitude_error,
    best_and_median,
    box_samples,
    machine,
    paper_problem,
    reference_final_pose,
    table,
    timings,
)

#: The base twist of the stage "with momentum" [m/s, rad/s] (tests/test_momentum.py's TWIST).
MOVING_TWIST = [0.03, -0.02, 0.01, 0.02, -0.025, 0.03]

#: Resolutions of the accuracy table: Magnus order -> steps; "loop" -> steps of the per-step loop.
ACCURACY_STEPS = {6: (8, 12, 16, 18, 20, 22, 24, 26, 28, 32), 4: (24, 48, 96, 192),
                  "loop": (100, 400, 1600, 6400)}
QUICK_STEPS = {6: (12, 20, 24, 28), 4: (48, 96), "loop": (400, 1600)}


def cost_table(problem, particles: int, rounds: int, loop_steps: int = 400) -> tuple[str, dict]:
    """Per-node cost of the engines, measured round-robin in one run."""
    robot, traj, disc = problem.robot, problem.trajectory, problem.discretization
    rng = np.random.default_rng(0)
    x = rng.uniform(-problem.search_bound, problem.search_bound, (particles, problem.dimension))
    nodes = particles * disc.nodes
    ranking = problem.ranking_problem.discretization
    data = robot.model.createData()
    q0 = robot.configuration(problem.task.base_position, problem.task.base_quaternion_wxyz,
                             traj.theta_initial)
    theta, _ = traj.evaluate(x, disc.node_times(traj.duration), derivatives=1)
    rows = list(identity_base_configurations(robot, theta.reshape(-1, robot.n_joints)))
    model, f = robot.model, pin.computeCentroidalMap
    loop_x = x[:2]
    grouped, grouped_data = grouped_model(model)
    group_rows = list(np.ascontiguousarray(rows).reshape(-1, GROUP_SIZE * model.nq))

    engines = {
        "per-step loop (rollout_stepwise)": (
            lambda: [rollout_stepwise(robot, traj, xi, q0, loop_steps, data) for xi in loop_x],
            len(loop_x) * loop_steps),
        "batched rollout": (
            lambda: rollout(robot, traj, x, problem.initial_rotation,
                            problem.task.base_position, disc), nodes),
        "F on the accurate rollout (problem.fitness)": (lambda: problem.fitness(x), nodes),
        f"F as the swarm ranks ({ranking.steps}-step rollout, per node of its own)": (
            lambda: problem.objective(x), particles * ranking.nodes),
        "bare computeCentroidalMap calls": (
            lambda: list(map(f, repeat(model), repeat(data), rows)), nodes),
        f"bare calls on {GROUP_SIZE} robot copies ({GROUP_SIZE} states per call)": (
            lambda: list(map(f, repeat(grouped), repeat(grouped_data), group_rows)), nodes),
    }
    samples = {name: [] for name in engines}
    for _ in range(rounds):
        for name, (fn, n) in engines.items():
            samples[name].extend(t / n for t in timings(fn, 1))
    floor = min(samples["bare computeCentroidalMap calls"])
    grouped_floor = min(samples[f"bare calls on {GROUP_SIZE} robot copies ({GROUP_SIZE} "
                                "states per call)"])
    loop = min(samples["per-step loop (rollout_stepwise)"])
    out_rows, best = [], {}
    for name, values in samples.items():
        b, m = best_and_median(values)
        best[name] = b
        out_rows.append([name, b * 1e6, m * 1e6, b / floor, b / grouped_floor, loop / b])
    header = ["engine", "best [µs/node]", "median [µs/node]", "× bare Pinocchio floor",
              "× grouped floor", "speed-up vs per-step loop"]
    note = (f"{particles} particles × {disc.nodes} nodes (Magnus-{disc.order}, {disc.steps} "
            f"steps) for the batched engine; the per-step loop at {loop_steps} steps, "
            f"{len(loop_x)} trajectories; best and median of {rounds} rounds.")
    return note + "\n\n" + table(header, out_rows), best


def stage_table(problem, particles: int, rounds: int) -> str:
    """F on the accurate rollout stage by stage, per node (best of ``rounds``)."""
    robot, traj, disc = problem.robot, problem.trajectory, problem.discretization
    x = np.random.default_rng(1).uniform(-problem.search_bound, problem.search_bound,
                                         (particles, problem.dimension))
    nodes = particles * disc.nodes
    t_nodes = disc.node_times(traj.duration)
    theta, theta_dot = traj.evaluate_by_joint(x, t_nodes, derivatives=1)
    th, thd = theta.transpose(0, 2, 1), theta_dot.transpose(0, 2, 1)
    maps, rates, padded = grouped_maps(robot, th, thd)
    h = traj.duration / disc.steps
    pose = np.hstack([problem.initial_rotation, np.reshape(problem.task.base_position, (3, 1))])
    model, f = robot.model, pin.computeCentroidalMap
    grouped, grouped_data = grouped_model(model)
    q = identity_base_configurations(robot, np.ascontiguousarray(th).reshape(-1, robot.n_joints))
    group_rows = list(q.reshape(-1, GROUP_SIZE * model.nq))
    term, task = problem.clearance_term, problem.task
    momentum = system_momentum(robot, task.base_position, task.base_quaternion_wxyz,
                               task.joint_initial, MOVING_TWIST)
    stages = {
        "joint states at the nodes (trajectory)":
            lambda: traj.evaluate_by_joint(x, t_nodes, derivatives=1),
        "centroidal maps (grouped_maps)": lambda: grouped_maps(robot, th, thd),
        f"  of which the bare calls ({GROUP_SIZE} states per call)":
            lambda: list(map(f, repeat(grouped), repeat(grouped_data), group_rows)),
        "twists, Magnus steps, poses (compiled, rollout_kernel.integrate)":
            lambda: integrate(maps, rates, padded, robot.total_mass, disc.steps, disc.order, h,
                              pose, False),
        "  the same in vectorized numpy (its statement)":
            lambda: _numpy_integration(maps, rates, padded, robot.total_mass, disc, h, pose),
        "whole rollout": lambda: rollout(robot, traj, x, problem.initial_rotation,
                                         task.base_position, disc),
        "  with momentum (collocation; base_twist 3.7 cm/s, 2.6 deg/s)": lambda: rollout(
            robot, traj, x, problem.initial_rotation, task.base_position, disc,
            momentum=momentum),
        "rate/acceleration terms (peak_excess)": lambda: problem.limit_violations(x),
        "clearance term (capsule proxy, 32 samples)": lambda: term.penalty(
            traj, x, None, problem.clearance_thresholds),
        "whole F (problem.fitness)": lambda: problem.fitness(x),
    }
    best = {name: min(timings(fn, rounds)) / nodes for name, fn in stages.items()}
    total = best["whole F (problem.fitness)"]
    out = [[name, b * 1e6, 100 * b / total] for name, b in best.items()]
    return table(["stage", "best [µs/node]", "% of F"], out)


def _numpy_integration(maps, rates, padded, mass, disc, h, pose) -> np.ndarray:
    """What the compiled loop does, as the numpy passes of its statement; the final poses.

    The twists of all states, the Magnus steps, their exponentials, then the steps composed.
    """
    xi = grouped_twists(maps, rates, mass).reshape(6, -1, padded)[:, :, :disc.nodes]
    xi = xi.reshape(6, xi.shape[1], disc.steps, disc.nodes_per_step)
    nodes = [np.ascontiguousarray(xi[..., j].transpose(0, 2, 1))
             for j in range(disc.nodes_per_step)]
    d_rot, d_pos = lie.exp_se3_components(rollout_module.magnus_components(nodes, h,
                                                                           disc.order))
    rot = np.broadcast_to(pose[:, :3, None], (3, 3, xi.shape[1])).copy()
    pos = np.broadcast_to(pose[:, 3:], (3, xi.shape[1])).copy()
    for k in range(disc.steps):
        pos = pos + np.einsum("ijp,jp->ip", rot, d_pos[:, k])
        rot = np.einsum("ijp,jkp->ikp", rot, d_rot[:, :, k])
    return rot, pos


def profile_text(problem, particles: int, calls: int = 10, top: int = 14) -> str:
    """Profile ``problem.objective`` on a generation (cProfile, by internal time)."""
    x = np.random.default_rng(2).uniform(-problem.search_bound, problem.search_bound,
                                         (particles, problem.dimension))
    problem.objective(x)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(calls):
        problem.objective(x)
    prof.disable()
    stream = io.StringIO()
    pstats.Stats(prof, stream=stream).sort_stats("tottime").print_stats(top)
    lines = [line for line in stream.getvalue().splitlines() if line.strip()]
    start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls"))
    return "\n".join([lines[start - 1].strip()] + lines[start:])


def accuracy_table(problem, samples: int, steps: dict) -> tuple[str, dict]:
    """Final-pose error against DOP853 and CoM drift, worst and median over the samples."""
    robot, traj, task = problem.robot, problem.trajectory, problem.task
    xs = box_samples(problem, samples)
    refs = [reference_final_pose(problem, x) for x in xs]
    data = robot.model.createData()
    q0 = robot.configuration(task.base_position, task.base_quaternion_wxyz, traj.theta_initial)
    rows, worst = [], {}
    com0 = [pin.centerOfMass(robot.model, data, robot.configuration(
        task.base_position, task.base_quaternion_wxyz, traj.theta_initial)).copy()]
    for method, counts in steps.items():
        for k in counts:
            att, pos, com = [], [], []
            if method == "loop":
                for x, (rot, p) in zip(xs, refs):
                    qs = rollout_stepwise(robot, traj, x, q0, k, data)
                    final = quaternion_xyzw_to_rotation(qs[-1][3:7])
                    att.append(attitude_error(final, rot))
                    pos.append(np.linalg.norm(qs[-1][:3] - p))
                    com.append(max(np.linalg.norm(pin.centerOfMass(robot.model, data, q)
                                                  - com0[0]) for q in qs))
                label, nodes = "per-step loop (midpoint)", k
            else:
                disc = Discretization(k, method)
                motion = rollout(robot, traj, xs, problem.initial_rotation, task.base_position,
                                 disc, record=True)
                theta = traj.evaluate(xs, motion.times, derivatives=0)[0]
                for i, (rot, p) in enumerate(refs):
                    att.append(attitude_error(motion.final_rotation[i], rot))
                    pos.append(np.linalg.norm(motion.final_position[i] - p))
                    quat = rotation_to_quaternion_wxyz(motion.rotation[i])
                    com.append(max(np.linalg.norm(pin.centerOfMass(
                        robot.model, data, robot.configuration(motion.position[i, j], quat[j],
                                                               theta[i, j])) - com0[0])
                        for j in range(motion.times.size)))
                label, nodes = f"Magnus-{method}", disc.nodes
            worst[(method, k)] = (max(att), max(pos), max(com))
            rows.append([label, k, nodes, max(att), float(np.median(att)), max(pos), max(com)])
    header = ["engine", "steps", "nodes", "worst attitude err [rad]",
              "median attitude err [rad]", "worst position err [m]", "worst CoM drift [m]"]
    note = (f"{len(xs)} coefficient vectors across the search box [-{problem.search_bound:g}, "
            f"{problem.search_bound:g}]^{problem.dimension} ({len(xs) - max(1, len(xs) // 5)} "
            f"uniform, {max(1, len(xs) // 5)} corners), seed 7; errors of the final base pose "
            "against DOP853 (rtol 1e-11, atol 1e-13); CoM drift: largest distance of the system "
            "CoM from its initial position over the step boundaries.")
    return note + "\n\n" + table(header, rows), worst


def main(argv=None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(prog="python -m bench.rollout", description=__doc__)
    parser.add_argument("--particles", type=int, default=200, help="batch size (default 200)")
    parser.add_argument("--rounds", type=int, default=9, help="timing rounds (default 9)")
    parser.add_argument("--samples", type=int, default=40,
                        help="coefficient vectors for the accuracy table (default 40)")
    parser.add_argument("--quick", action="store_true", help="fewer rounds, samples, steps")
    parser.add_argument("--no-accuracy", action="store_true", help="skip the accuracy table")
    parser.add_argument("--profile", action="store_true", help="also print a cProfile")
    args = parser.parse_args(argv)
    rounds = 3 if args.quick else args.rounds
    samples = 6 if args.quick else args.samples
    problem = paper_problem()
    print(f"Machine: {machine()}\n")
    print("## Cost per joint state\n")
    text, _ = cost_table(problem, args.particles, rounds)
    print(text + "\n")
    print("## The batched engine, stage by stage\n")
    print(stage_table(problem, args.particles, rounds) + "\n")
    if args.profile:
        print("## cProfile of the objective (10 calls, by internal time)\n")
        print("```\n" + profile_text(problem, args.particles) + "\n```\n")
    if not args.no_accuracy:
        print("## Accuracy against DOP853\n")
        text, _ = accuracy_table(problem, samples, QUICK_STEPS if args.quick else ACCURACY_STEPS)
        print(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
