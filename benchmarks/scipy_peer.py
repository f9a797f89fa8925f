"""A yardstick, not part of Swerve: the paper's closed loop hand-rolled in
NumPy and SciPy, as a user who does not want Drake would write it.

The same equations as Swerve's `full` variant: the reference (38), eta (16)-(19),
psi (14) with J and h, the feedback scales (28)-(32) with a and B, the PD (37),
the linearizing torque (27) with the closed-form M and k of the paper's arm
(docs/reading.md, section 1), and the plant M theta_ddot + k = tau; integrated with
``scipy.integrate.solve_ivp`` (RK23, the same order as Swerve's RK3, at the
same relative accuracy). The controller's formulas are Swerve's plain functions
(swerve.systems.region, scaling, control, reference), which use no Drake: the
peer differs from Swerve in what runs them, not in the math. The clearance is
the analytic centre-line distance (capsules around the link centre lines
against a cylinder), which is exactly what SceneGraph measures for these
shapes.
"""

from __future__ import annotations

import math
import time

import numpy as np

L1, L2 = 0.25, 0.30
RHO1, RHO2, RHO3 = 2.55, 0.72, 2.60
D1, D2 = 0.2415, 0.2457
PAD = 0.30  # link capsule radius 0.21 + cylinder radius 0.09, m
OBSTACLE = (0.0, 0.70)


def mass_and_bias(q2, v1, v2):
    """M(theta) and k(theta, theta_dot) of the paper's arm (docs/reading.md, section 1)."""
    c2, s2 = math.cos(q2), math.sin(q2)
    m12 = RHO2 + L1 * RHO3 * c2
    M = ((RHO1 + RHO2 + 2 * L1 * RHO3 * c2, m12), (m12, RHO2))
    k = (
        -L1 * RHO3 * s2 * (v2 * v2 + 2 * v1 * v2) + D1 * v1,
        L1 * RHO3 * s2 * v1 * v1 + D2 * v2,
    )
    return M, k


def _segment_distance(p, q, c):
    d = q - p
    t = np.clip(np.einsum("ij,ij->i", c - p, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return np.linalg.norm(p + t[:, None] * d - c, axis=1)


def clearance(theta) -> np.ndarray:
    """The centre-line clearance at each theta (n x 2), m."""
    theta = np.atleast_2d(theta)
    base = np.zeros_like(theta)
    elbow = L1 * np.column_stack([np.cos(theta[:, 0]), np.sin(theta[:, 0])])
    angle = theta[:, 0] + theta[:, 1]
    tip = elbow + L2 * np.column_stack([np.cos(angle), np.sin(angle)])
    c = np.broadcast_to(np.asarray(OBSTACLE), theta.shape)
    return np.minimum(_segment_distance(base, elbow, c), _segment_distance(elbow, tip, c)) - PAD


def make_rhs(scenario):
    """f(t, y) of y = (theta1, theta2, theta1_dot, theta2_dot, tau) for the full variant."""
    from swerve.systems.control import check_gains, linearized_acceleration, pd_law
    from swerve.systems.reference import reference_terms
    from swerve.systems.region import psi_terms
    from swerve.systems.scaling import feedback_terms_flat, feedforward_scale_flat

    region, path, vmax = scenario.regions[0], scenario.path(), scenario.control.vmax
    g1, g2 = scenario.control.gamma
    kp, kd = check_gains(scenario.control.kp, scenario.control.kd)

    def rhs(t, y):
        q1, q2, v1, v2, tau = y
        ref = reference_terms(region, path, tau)
        s = feedforward_scale_flat(region, *ref, vmax)
        desired = (ref[0], ref[1], ref[2] / s, ref[3] / s)
        p = psi_terms(region, q1, q2, v1, v2)
        s1, s2, a1, a2, b11, b22 = feedback_terms_flat(region, *p[:4], g1, g2)
        v = pd_law(desired, p[:4], (s1, s2), kp, kd, wraps=(0,))  # the polar map wraps phi
        u1, u2 = linearized_acceleration(v, (a1, a2, b11, 0.0, 0.0, b22), p[4:10])
        M, (k1, k2) = mass_and_bias(q2, v1, v2)
        (m11, m12), (_, m22) = M
        torque1 = k1 + m11 * u1 + m12 * u2  # (27)
        torque2 = k2 + m12 * u1 + m22 * u2
        # The plant: M theta_ddot = tau - k.
        r1, r2 = torque1 - k1, torque2 - k2
        det = m11 * m22 - m12 * m12
        return (v1, v2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det, 1.0 / s)

    return rhs


def peer_run(scenario=None, *, rtol: float = 1e-4, atol: float = 1e-7) -> dict:
    """One run of the peer: AdvanceTo's equivalent wall time and the summary
    figures Swerve's benchmark compares (peak joint rates from the steps,
    minimum clearance on the dense output, settle time)."""
    from scipy.integrate import solve_ivp

    from swerve.diagrams.run_figures import settle_time, time_above
    from swerve.diagrams.scenario import PAPER
    from swerve.systems.reference import reference_terms
    from swerve.systems.region import psi_inverse

    scenario = PAPER if scenario is None else scenario
    rhs = make_rhs(scenario)
    y0 = [*scenario.theta_initial(), *scenario.theta_dot_initial(), 0.0]
    start = time.perf_counter()
    sol = solve_ivp(
        rhs, (0.0, scenario.duration), y0, method="RK23", rtol=rtol, atol=atol, dense_output=True
    )
    wall = time.perf_counter() - start
    t, y = sol.t, sol.y.T
    path = scenario.path()
    target = psi_inverse(
        scenario.regions[0], reference_terms(scenario.regions[0], path, path.end_time)[:2]
    )
    # The minimum clearance between the steps: the dense output on a 0.1 ms grid.
    fine = np.arange(0.0, scenario.duration, 1e-4)
    return {
        "wall_s": wall,
        "steps": len(t) - 1,
        "derivative_evaluations": int(sol.nfev),
        "max_joint_rate": np.abs(y[:, 2:4]).max(axis=0).tolist(),
        "min_clearance_m": float(clearance(sol.sol(fine)[:2].T).min()),
        "settle_time_s": settle_time(t, y[:, :2], target),
        "time_above_vmax_s": time_above(t, y[:, 2:4], scenario.control.vmax),
        "final_error_rad": float(np.max(np.abs(y[-1, :2] - target))),
    }
