"""Does Drake's differential IK (the `diffik` baseline) use a redundant arm's
null space to go around an obstacle? Measured on problem files (for example
the problem-NNN.toml that `swerve bench --arm panda` writes):

    python benchmarks/diffik_null_space.py FILE [FILE ...]

Each problem runs with `diffik`. Along the run the deviation
d(t) = theta(t) - theta_r(t) of the arm from its reference is split by the
tip's translational Jacobian J (3 x n, at theta_r(t)) into the part that
moves the tip, J+ J d, and the part in J's null space, d - J+ J d (which
moves the links and leaves the tip where theta_r puts it). Printed per
problem, and as medians:

- the least clearance of the reference and of the arm (how far the arm got
  out of the obstacle);
- the largest tip deviation |p_tip(theta) - p_tip(theta_r)| (m);
- at the time of the reference's least clearance: |d| (rad), the share of
  it in the null space (a random direction of n joints has sqrt((n-3)/n)
  of it there: 0.76 for 7), and the clearance of theta_r + the null-space
  part alone against theta_r's and theta's: how much of the way out the null
  space gave.

Needs the robots extra for the Panda's problems.
"""

from __future__ import annotations

import sys

import numpy as np

from swerve.diagrams.plane_checks import clearances
from swerve.diagrams.planning import planning
from swerve.diagrams.run import SimulationError, simulate
from swerve.diagrams.scenario_file import load_scenario
from swerve.urdf import TIP_FRAME


def tip_terms(scenario):
    """poses -> (tip positions, translational Jacobians) of the planning model."""
    from pydrake.multibody.tree import JacobianWrtVariable

    model = planning(scenario)
    plant = model.plant
    context = plant.CreateDefaultContext()
    tip = plant.GetFrameByName(TIP_FRAME, model.arm)
    world = plant.world_frame()

    def at(theta):
        plant.SetPositions(context, np.asarray(theta, dtype=float))
        p = tip.CalcPoseInWorld(context).translation()
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kQDot, tip, np.zeros(3), world, world
        )
        return p, J

    return at


def measure(path: str) -> dict:
    scenario = load_scenario(path).replace(**{"control.variant": "diffik"})
    try:
        result = simulate(scenario)
    except SimulationError as err:
        result = err.result
    tr = result.traces
    theta, theta_r = tr["theta"], tr["theta_r"]
    at = tip_terms(scenario)
    tip_dev = max(np.linalg.norm(at(q)[0] - at(r)[0]) for q, r in zip(theta, theta_r, strict=True))
    i = int(np.argmin(tr["reference_clearance"]))
    d = theta[i] - theta_r[i]
    J = at(theta_r[i])[1]
    moves_tip = np.linalg.pinv(J) @ (J @ d)
    null = d - moves_tip
    oracle = clearances(scenario)
    c_ref, c_null, c_arm = oracle(np.array([theta_r[i], theta_r[i] + null, theta[i]]))
    return {
        "reference_min_mm": 1000 * float(tr["reference_clearance"].min()),
        "arm_min_mm": 1000 * float(tr["clearance"].min()),
        "tip_deviation_mm": 1000 * float(tip_dev),
        "deviation_rad": float(np.linalg.norm(d)),
        "null_share": float(np.linalg.norm(null) / max(np.linalg.norm(d), 1e-12)),
        "at_crossing_mm": (1000 * float(c_ref), 1000 * float(c_null), 1000 * float(c_arm)),
    }


def main(paths) -> None:
    out = []
    for path in paths:
        m = measure(path)
        out.append(m)
        ref, null, arm = m["at_crossing_mm"]
        print(
            f"{path}: reference {m['reference_min_mm']:.1f} mm, arm {m['arm_min_mm']:.1f} mm; "
            f"tip off by at most {m['tip_deviation_mm']:.1f} mm; at the crossing |d| = "
            f"{m['deviation_rad']:.3f} rad, {100 * m['null_share']:.0f} % in the null space; "
            f"clearance there: reference {ref:.1f}, reference + null part {null:.1f}, "
            f"arm {arm:.1f} mm",
            flush=True,
        )
    if out:
        med = {k: float(np.median([m[k] for m in out])) for k in out[0] if k != "at_crossing_mm"}
        crossing = np.median([m["at_crossing_mm"] for m in out], axis=0)
        print(
            f"\n{len(out)} problems, medians: reference {med['reference_min_mm']:.1f} mm, arm "
            f"{med['arm_min_mm']:.1f} mm, tip deviation {med['tip_deviation_mm']:.1f} mm, |d| "
            f"{med['deviation_rad']:.3f} rad, null-space share {100 * med['null_share']:.0f} %; "
            f"at the crossing: reference {crossing[0]:.1f}, reference + null part "
            f"{crossing[1]:.1f}, arm {crossing[2]:.1f} mm"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
