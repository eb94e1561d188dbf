"""The summary ``python -m planner.solve`` prints: F by term, the base, the end effector, the cost.

Read from the result document (``result.json``), in the units people read: degrees for the
attitude, millimetres for positions, what each term of F means.
"""

from __future__ import annotations

import numpy as np


def term_line(doc: dict) -> str:
    """``F = sum of term / scale``, each term's share named."""
    shares = [f"{doc['terms'][k] / doc['weights'][k]:.4g} {k}" for k in doc["terms"]]
    return f"F = {doc['fitness']:.4f} = " + " + ".join(shares)


def limit_line(doc: dict) -> str:
    """The joint limits: the largest peak rate and acceleration, each of its limit, and a verdict.

    ``within, proved`` (the bounds within too), ``within on the dense check, not proved`` (the
    motion within, a bound over, as F's limit terms say) or ``EXCEEDED``.
    """
    lim = doc["limits"]
    share = [float(np.max(np.asarray(lim[f"{k}_peak"]) / np.asarray(doc[f"{k}_limit"])))
             for k in ("rate", "acceleration")]
    verdict = ("within, proved" if lim["proved"] else "within on the dense check, not proved "
               "(a peak bound is over)") if lim["within"] else "EXCEEDED"
    return (f"joint limits: peak rate {share[0] * 100:.2f} %, peak acceleration "
            f"{share[1] * 100:.2f} % of the limit: {verdict}")
def _turned(doc: dict) -> str:
    """`` and x deg`` of a pose target's orientation error (empty without one)."""
    turned = doc.get("ee_orientation_error_deg")
    return "" if turned is None else f" and {turned:.3g} deg"


def summary(doc: dict) -> str:
    """The summary lines of a result document."""
    t, peak, err = doc["terms"], doc["base_peak"], doc["base_error"]
    miss_mm = doc["ee_miss"] * 1e3
    reach = {"exact": "exact reach", "paper": "paper reach: plan, then the eqs. (6.8)-(6.9) "
             "correction", "joints": "joint target"}[doc["reach"]]
    lines = [
        term_line(doc),
        f"  attitude = ||dq|| = sin(phi/2) = {t['attitude']:.3e}; position = ||dp|| "
        f"[m]; rate, acceleration = amount the peak bounds are over the joint limits (0 = "
        f"within at every t); reach = "
        f"end-effector miss over the tolerance [m]; clearance = shortfall below "
        f"{doc.get('clearance', 0) * 1e3:g} mm between bodies [m]",
        f"base attitude change {err['attitude_deg']:.4f} deg at the end "
        f"(peak {peak['attitude_deg']:.3f} deg at t = {peak['attitude_t']:.2f} s)",
        f"base position error {np.linalg.norm(err['position']) * 1e3:.3f} mm at the end "
        f"(peak {peak['position'] * 1e3:.2f} mm at t = {peak['position_t']:.2f} s)",
        f"end effector {miss_mm:.3g} mm{_turned(doc)} from the target at the end: "
        f"{'reached' if doc['reached'] else 'NOT reached'} ({reach})",
    ]
    momentum = doc.get("momentum") or {}
    linear, angular = (np.linalg.norm(momentum.get(k, [0.0])) for k in ("linear", "angular"))
    if linear or angular:
        lines.append(f"momentum |P| = {linear:.4g} kg m/s, |L| = {angular:.4g} kg m^2/s about "
                     "the system CoM: conserved, the base drifts (docs/momentum.md)")
    if doc.get("limits"):
        lines.append(limit_line(doc))
    if doc.get("collision"):
        c = doc["collision"]
        lines.append(f"closest approach {c['min_distance'] * 1e3:.2f} mm ({c['pair'][0]} - "
                     f"{c['pair'][1]} at t = {c['t']:.2f} s) against the "
                     f"{c['clearance'] * 1e3:g} mm clearance: {_clearance_verdict(doc)}")
        if doc.get("clearance_kept") is False:
            lines.append("  the local stages' coal constraints found no plan on the target that "
                         "keeps it (docs/collision.md, \"Clearance as a guarantee\")")
    elif doc.get("collision_checked") is False:
        why = ("[task] clearance = 0 turns it off" if not doc.get("clearance")
               else "no collision geometry to check")
        lines.append(f"collision NOT checked ({why})")
    approach = doc.get("approach")
    if approach:
        lines.append(approach_line(approach))
    if doc["reach"] == "paper" and doc.get("first_motion"):
        first = doc["first_motion"]
        lines.append(f"  before the correction: {first['ee_miss'] * 1e3:.2f} mm from the target, "
                     f"base {first['attitude_deg']:.4f} deg, "
                     f"{first['position_error'] * 1e3:.3f} mm, F = {first['fitness']:.4f}")
    if doc.get("refine"):
        r = doc["refine"]
        lines.append(f"refine (SLSQP on path and Theta_d): F {r['start_fitness']:.6f} -> "
                     f"{r['fitness']:.6f} in {r['evaluations']} rollouts (from the {r['start']} "
                     "start)")
    if doc.get("polish"):
        p = doc["polish"]
        lines.append(f"polish: F {p['start_fitness']:.6f} -> {p['fitness']:.6f} in "
                     f"{p['evaluations']} evaluations ({p['status']})")
    lines.append(f"{doc['evaluations']} evaluations, {doc['generations']} generations, "
                 f"{doc['wall_time_s']:.2f} s ({doc['status']})")
    return "\n".join(lines)


def approach_line(approach: dict) -> str:
    """The straight approach ([task] approach_distance): its length, time and deviations."""
    if "failed" in approach:
        return f"approach NOT planned: {approach['failed']}"
    return (f"approach {approach['distance'] * 1e3:g} mm along the target's z axis in "
            f"{approach['duration']:.3f} s: within {approach['max_axis_deviation']:.2g} m of "
            f"the axis and {approach['max_orientation_deviation_deg']:.2g} deg of the "
            f"orientation at {approach['checked_instants']} instants")


def _clearance_verdict(doc: dict) -> str:
    """Kept or not (a pair closer at the start keeps its start distance), and any contact."""
    c, kept = doc["collision"], doc.get("clearance_kept")
    verdict = {True: "kept", False: "NOT kept", None: "unknown"}[kept]
    if kept and c["min_distance"] < c["clearance"]:
        verdict += " (the pairs that start closer come no closer)"
    return verdict + (", collision-free" if doc["collision_free"] else ", COLLIDES")
