"""Which interpolation reproduces an export: ``python -m bench.interpolation [--quick]``.

A controller that replays a CSV export (``python -m planner.export``) sees joint samples at the
export's rate and interpolates between them. On a free-floating robot the joints' path drives
the base (momentum conservation), so a joint path that differs between the samples moves the
base elsewhere, and the end effector misses the target although the last sample is exact.

For the paper's method (``configs/paper.toml``) and the B-spline plan
(``configs/paper_bspline.toml``), planned at the
config's budget and seed (``--quick``: 2 generations), each row replays the export at one rate:
the joints between the samples by linear interpolation of the positions (the velocity the
constant slope) or by cubic Hermite interpolation of the positions and the velocity column,
the base integrated along that joint motion (DOP853 on the quaternion and position, rtol 1e-12,
one solve per sample interval, the base twist from Pinocchio's centroidal map), and the end
effector placed at the last sample. The ``exact`` row integrates the plan's own trajectory the
same way (the integrator's floor). ``miss`` is the end effector's distance from the target;
``reached`` whether it is within the planner's 1e-6 m.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from planner.api import load_problem, solve_problem
from planner.config.files import PAPER_CONFIG
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.export.formats import resample, trajectory_from_result
from planner.model.coupling import base_twists
from planner.results.outcome import REACHED_TOLERANCE

from .common import machine, table

#: The plans: name, then ``load_problem``'s config (the paper's method and the B-spline family).
CASES = {"paper": str(PAPER_CONFIG),
         "paper_bspline": str(Path(__file__).resolve().parent.parent / "configs"
                              / "paper_bspline.toml")}
#: Export rates [Hz] replayed by linear interpolation (``--quick``: the first two).
RATES = (25, 50, 75, 100, 110, 125, 150, 200, 400, 1000)
#: Rates [Hz] replayed by cubic Hermite interpolation.
HERMITE_RATES = (10, 100)


def _exact(doc):
    """The plan's own joint state (theta, theta_dot) at one time [s]."""
    segments = trajectory_from_result(doc)

    def state(t):
        seg = next((s for s in reversed(segments) if t >= s.start_time), segments[0])
        theta, rate, _ = seg.evaluate(np.array([t - seg.start_time]))
        return theta[0], rate[0]
    return state


def _linear(t0, t1, p0, p1, v0, v1):
    slope = (p1 - p0) / (t1 - t0)
    return lambda t: (p0 + (t - t0) * slope, slope)


def _hermite(t0, t1, p0, p1, v0, v1):
    h = t1 - t0

    def state(t):
        s = (t - t0) / h
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, \
            s**3 - s**2
        d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, \
            3 * s**2 - 2 * s
        theta = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        return theta, (d00 * p0 + d01 * p1) / h + d10 * v0 + d11 * v1
    return state


def replay_miss(robot, doc, samples, law) -> float:
    """End-effector miss [m] of the joint motion ``law`` through the samples (None: exact)."""
    exact = _exact(doc) if law is None else None
    base = doc["base_initial"]
    y = np.concatenate([base["quaternion_wxyz"], base["position"]]).astype(float)
    t, p, v = samples.t, samples.positions, samples.velocities
    for k in range(t.size - 1):
        state = exact if law is None else law(t[k], t[k + 1], p[k], p[k + 1], v[k], v[k + 1])

        def rhs(time, y, state=state):
            theta, theta_dot = state(time)
            xi = base_twists(robot, theta[None], theta_dot[None])[0]
            ox, oy, oz = xi[3:]
            omega = np.array([[0, -ox, -oy, -oz], [ox, 0, oz, -oy], [oy, -oz, 0, ox],
                              [oz, oy, -ox, 0]])
            quat = y[:4] / np.linalg.norm(y[:4])
            return np.concatenate([0.5 * omega @ y[:4],
                                   quaternion_wxyz_to_rotation(quat) @ xi[:3]])

        y = solve_ivp(rhs, (t[k], t[k + 1]), y, method="DOP853", rtol=1e-12,
                      atol=1e-14).y[:, -1]
    quat = rotation_to_quaternion_wxyz(quaternion_wxyz_to_rotation(y[:4] / np.linalg.norm(y[:4])))
    ee = robot.ee_position(robot.configuration(y[4:], quat, p[-1]))
    return float(np.linalg.norm(ee - np.asarray(doc["ee_target"])))


def rows(name, config, quick: bool):
    """The table's rows of one plan."""
    problem = load_problem(config=config)
    plan = solve_problem(problem, workers=1, **({"generations": 2} if quick else {}))
    doc, robot = plan.document, problem.robot
    rates = RATES[:2] if quick else RATES
    out = []
    first = resample(doc, rates[0], robot)
    miss = replay_miss(robot, doc, first, None)
    out.append([name, "exact", f"{rates[0]:g}", f"{miss:.2e}", str(miss <= REACHED_TOLERANCE)])
    for law_name, law, law_rates in (("linear", _linear, rates),
                                     ("cubic Hermite", _hermite, HERMITE_RATES)):
        for rate in law_rates:
            miss = replay_miss(robot, doc, resample(doc, rate, robot), law)
            out.append([name, law_name, f"{rate:g}", f"{miss:.2e}",
                        str(miss <= REACHED_TOLERANCE)])
    out.append([name, "result.json ee_miss", "", f"{doc['ee_miss']:.2e}", str(doc["reached"])])
    return out


def main(argv=None) -> int:
    """Print the table (markdown)."""
    parser = argparse.ArgumentParser(prog="python -m bench.interpolation", description=__doc__)
    parser.add_argument("--quick", action="store_true",
                        help="2 generations, the first two rates: checks that it runs")
    args = parser.parse_args(argv)
    found = [row for name, config in CASES.items() for row in rows(name, config, args.quick)]
    print(machine())
    print(table(["plan", "replay", "rate [Hz]", "miss [m]", "reached (1e-6 m)"], found,
                "llrrl"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
