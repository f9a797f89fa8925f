"""Several regions: psi = P o D, one radial squeeze per region (SPEC section 9).

Groundwork for several obstacles (plain functions, not yet wired into the
diagram). The paper's psi factors as psi0 o D1 with the radial squeeze

    D1(theta) = theta0 + nu(r, phi) e_r(phi)   for r < k mu(phi),  theta beyond,

(so psi0(D1(theta)) = (phi, nu)). Squeezes whose S2 closures are disjoint
compose: D = D_i on S2_i and the identity elsewhere. The output map P is the
polar map psi0 about the first region's theta0 (exactly the paper for one
region) or the identity (Cartesian x).

J and h in closed form: with the polar rates of theta about theta0_i
(phi_dot, nu_dot) and their second-order terms from psi_terms,

    J_D = e_r grad(nu)' + nu e_phi grad(phi)',
    h_D = (nu_ddot - nu phi_dot^2) e_r + (2 nu_dot phi_dot + nu phi_ddot) e_phi,

and for x = P(y), y = D(theta): J = J_P J_D, h = J_P h_D + h_P(y, J_D theta_dot).
"""

from __future__ import annotations

import math

import numpy as np

from swerve.systems.region import JointSpaceRegion, mu, psi_terms

OUTPUT_MAPS = ("polar", "identity")


def in_s2(region: JointSpaceRegion, theta) -> bool:
    """theta strictly inside S2 (r < k mu(phi)) of the region, in the plane."""
    d1, d2 = theta[0] - region.theta0[0], theta[1] - region.theta0[1]
    return math.hypot(d1, d2) < region.k * mu(region, math.atan2(d2, d1))


def squeeze_terms(region: JointSpaceRegion, theta, theta_dot):
    """(y, J_D, h_D) of the radial squeeze D of one region at (theta, theta_dot):
    y = D(theta), J_D = dD/dtheta (2x2), h_D = theta_dot' Hess(D) theta_dot."""
    if not in_s2(region, theta):
        return np.array(theta, dtype=float), np.eye(2), np.zeros(2)
    phi, nu, phi_dot, nu_dot, j11, j12, j21, j22, phi_ddot, nu_ddot = psi_terms(
        region, theta[0], theta[1], theta_dot[0], theta_dot[1]
    )
    e_r = np.array([math.cos(phi), math.sin(phi)])
    e_phi = np.array([-math.sin(phi), math.cos(phi)])
    y = np.asarray(region.theta0) + nu * e_r
    J = np.outer(e_r, [j21, j22]) + nu * np.outer(e_phi, [j11, j12])
    h = (nu_ddot - nu * phi_dot * phi_dot) * e_r + (2.0 * nu_dot * phi_dot + nu * phi_ddot) * e_phi
    return y, J, h


def _polar_terms(center, y, y_dot):
    """x = psi0(y) about center, its Jacobian and second-order term."""
    d1, d2 = y[0] - center[0], y[1] - center[1]
    r2 = d1 * d1 + d2 * d2
    r = math.sqrt(r2)
    J = np.array([[-d2 / r2, d1 / r2], [d1 / r, d2 / r]])
    phi_dot, r_dot = J @ y_dot
    h = np.array([-2.0 * r_dot * phi_dot / r, r * phi_dot * phi_dot])
    return np.array([math.atan2(d2, d1), r]), J, h


def composed_terms(regions, theta, theta_dot, output: str = "polar"):
    """(x, J, h) of psi = P o D for regions with pairwise disjoint S2 closures.

    Args:
        regions: the JointSpaceRegions; the first one's theta0 centres P.
        output: "polar" (psi0 about the first theta0: the paper for one
            region) or "identity" (x = D(theta)).
    """
    if output not in OUTPUT_MAPS:
        raise ValueError(f"output must be one of {', '.join(OUTPUT_MAPS)}, got {output!r}")
    theta, theta_dot = np.asarray(theta, dtype=float), np.asarray(theta_dot, dtype=float)
    y, J_D, h_D = theta, np.eye(2), np.zeros(2)
    for region in regions:  # at most one S2 holds theta: D = D_i there
        if in_s2(region, theta):
            y, J_D, h_D = squeeze_terms(region, theta, theta_dot)
            break
    if output == "identity":
        return y, J_D, h_D
    x, J_P, h_P = _polar_terms(regions[0].theta0, y, J_D @ theta_dot)
    return x, J_P @ J_D, J_P @ h_D + h_P


def composed_inverse(regions, x, output: str = "polar"):
    """theta = psi^-1(x) = D^-1(P^-1(x)): D_i^-1 where P^-1(x) lies in the
    squeezed S2_i (D_i maps S2_i minus S1_i onto S2_i minus theta0_i), the
    identity elsewhere."""
    from swerve.systems.region import r_of_nu_derivatives

    if output not in OUTPUT_MAPS:
        raise ValueError(f"output must be one of {', '.join(OUTPUT_MAPS)}, got {output!r}")
    x = np.asarray(x, dtype=float)
    if output == "polar":
        c = regions[0].theta0
        y = np.array([c[0] + x[1] * math.cos(x[0]), c[1] + x[1] * math.sin(x[0])])
    else:
        y = x
    for region in regions:
        # D_i keeps S2_i (it maps r in [mu, k mu) onto nu in [0, k mu)).
        if in_s2(region, y):
            d1, d2 = y[0] - region.theta0[0], y[1] - region.theta0[1]
            phi = math.atan2(d2, d1)
            r = r_of_nu_derivatives(region, phi, math.hypot(d1, d2)).r
            return np.array(
                [region.theta0[0] + r * math.cos(phi), region.theta0[1] + r * math.sin(phi)]
            )
    return y
