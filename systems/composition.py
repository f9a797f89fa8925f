"""Several regions: psi = P o D, one radial squeeze per region (docs/reading.md, section 9).

The paper's psi factors as psi0 o D1 with the radial squeeze

    D1(theta) = theta0 + nu(r, phi) e_r(phi)   for r < k mu(phi),  theta beyond,

(so psi0(D1(theta)) = (phi, nu)). Squeezes whose S2 closures are disjoint
compose: D = D_i on S2_i and the identity elsewhere, in any order, and
D^-1 = D_i^-1 on S2_i. The output map P is the polar map psi0 about the first
region's theta0 (exactly the paper for one region) or the identity
(Cartesian x = D(theta): psi is the identity away from the obstacles).

J and h in closed form: with the polar rates of theta about theta0_i
(phi_dot, nu_dot) and the second-order terms (phi_ddot, nu_ddot) of
region.psi_terms,

    J_D = e_r grad(nu)' + nu e_phi grad(phi)',
    h_D = (nu_ddot - nu phi_dot^2) e_r + (2 nu_dot phi_dot + nu phi_ddot) e_phi,

and for x = P(y), y = D(theta): J = J_P J_D, h = J_P h_D + h_P(y, J_D theta_dot).

Transform holds the regions and the output map and gives the blocks what
they need in their hot-path form (floats in, flat tuples out): psi's terms,
psi^-1 with its rate, and the reference x_r = P(theta_r) with its rate.
``psi_value`` is psi written again from its definition for any scalar type
(float or AutoDiffXd): the independent form the tests differentiate.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from swerve.systems.ellipsoid import JointTransform
from swerve.systems.region import (
    JointSpaceRegion,
    mu,
    mu_derivatives,
    psi_inverse_and_rate_terms,
    psi_terms,
    solve_a2,
)

OUTPUT_MAPS = ("polar", "identity")
"""The output maps P of psi = P o D: "polar" (psi0 about the first region's
theta0; the paper for one region) or "identity" (x = D(theta))."""


def in_s2(region: JointSpaceRegion, theta) -> bool:
    """theta strictly inside S2 (r < k mu(phi)) of the region, in the plane."""
    d1, d2 = theta[0] - region.theta0[0], theta[1] - region.theta0[1]
    return math.hypot(d1, d2) < region.k * mu(region, math.atan2(d2, d1))


def _polar_of(center, y1, y2, w1, w2) -> tuple:
    """(phi, r, phi_dot, r_dot) of the point (y1, y2) moving at (w1, w2),
    about ``center``."""
    d1, d2 = y1 - center[0], y2 - center[1]
    r2 = d1 * d1 + d2 * d2
    r = math.sqrt(r2)
    return math.atan2(d2, d1), r, (d1 * w2 - d2 * w1) / r2, (d1 * w1 + d2 * w2) / r


def squeeze_terms_flat(region: JointSpaceRegion, q1, q2, v1, v2) -> tuple | None:
    """(y, y_dot, J_D row-major, h_D) of one region's squeeze D as ten floats,
    or None where theta lies outside S2 (D is the identity there)."""
    d1, d2 = q1 - region.theta0[0], q2 - region.theta0[1]
    if math.hypot(d1, d2) >= region.k * mu_derivatives(region, math.atan2(d2, d1))[0]:
        return None
    phi, nu, phi_dot, nu_dot, g11, g12, g21, g22, phi_ddot, nu_ddot = psi_terms(
        region, q1, q2, v1, v2
    )
    c, s = math.cos(phi), math.sin(phi)
    # e_r = (c, s), e_phi = (-s, c); J_D = e_r grad(nu)' + nu e_phi grad(phi)'.
    hr = nu_ddot - nu * phi_dot * phi_dot
    hphi = 2.0 * nu_dot * phi_dot + nu * phi_ddot
    return (
        region.theta0[0] + nu * c,
        region.theta0[1] + nu * s,
        nu_dot * c - nu * phi_dot * s,
        nu_dot * s + nu * phi_dot * c,
        c * g21 - nu * s * g11,
        c * g22 - nu * s * g12,
        s * g21 + nu * c * g11,
        s * g22 + nu * c * g12,
        hr * c - hphi * s,
        hr * s + hphi * c,
    )


def squeeze_terms(region: JointSpaceRegion, theta, theta_dot):
    """(y, J_D, h_D) of the radial squeeze D of one region at (theta, theta_dot):
    y = D(theta), J_D = dD/dtheta (2x2), h_D = theta_dot' Hess(D) theta_dot."""
    t = squeeze_terms_flat(region, theta[0], theta[1], theta_dot[0], theta_dot[1])
    if t is None:
        return np.array(theta, dtype=float), np.eye(2), np.zeros(2)
    return np.array(t[0:2]), np.array(t[4:8]).reshape(2, 2), np.array(t[8:10])


class Transform:
    """psi = P o D for regions whose S2 closures are pairwise disjoint.

    One region with the polar output map is the paper's psi (14), computed
    by the very same functions (swerve.systems.region), so the paper's
    figures do not move. The caller checks disjointness
    (swerve.diagrams.fitting.check_regions); where two S2 overlapped, the
    first region holding theta would win.

    Args:
        regions: the JointSpaceRegions, at least one; the first one's theta0
            centres the polar output map.
        output: "polar" or "identity" (OUTPUT_MAPS).
    """

    def __init__(self, regions, output: str = "polar"):
        regions = (regions,) if isinstance(regions, JointSpaceRegion) else tuple(regions)
        if not regions or not all(isinstance(r, JointSpaceRegion) for r in regions):
            raise ValueError(f"regions must be one or more JointSpaceRegions, got {regions!r}")
        if output not in OUTPUT_MAPS:
            raise ValueError(f"output must be one of {', '.join(OUTPUT_MAPS)}, got {output!r}")
        self.regions = regions
        self.output = output
        self.center = regions[0].theta0
        self.num_joints = 2
        if len(regions) == 1 and output == "polar":
            # The paper's psi, with no composition in the hot path.
            self.terms = partial(psi_terms, regions[0])
            self.inverse_terms = partial(psi_inverse_and_rate_terms, regions[0])

    @property
    def is_paper(self) -> bool:
        """One region and the polar output map: the paper's psi (14)."""
        return len(self.regions) == 1 and self.output == "polar"

    def __repr__(self) -> str:
        return f"Transform({len(self.regions)} region(s), output={self.output!r})"

    def terms(self, q1, q2, v1, v2) -> tuple:
        """x, x_dot, J (row-major) and h of psi at (theta, theta_dot): ten floats."""
        y = None
        for region in self.regions:  # at most one S2 holds theta: D = D_i there
            y = squeeze_terms_flat(region, q1, q2, v1, v2)
            if y is not None:
                break
        if y is None:
            y = (q1, q2, v1, v2, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
        if self.output == "identity":
            return y
        y1, y2, w1, w2, j11, j12, j21, j22, hd1, hd2 = y
        phi, r, phi_dot, r_dot = _polar_of(self.center, y1, y2, w1, w2)
        d1, d2 = y1 - self.center[0], y2 - self.center[1]
        r2 = r * r
        p11, p12, p21, p22 = -d2 / r2, d1 / r2, d1 / r, d2 / r
        return (
            phi,
            r,
            phi_dot,
            r_dot,
            p11 * j11 + p12 * j21,
            p11 * j12 + p12 * j22,
            p21 * j11 + p22 * j21,
            p21 * j12 + p22 * j22,
            p11 * hd1 + p12 * hd2 - 2.0 * r_dot * phi_dot / r,
            p21 * hd1 + p22 * hd2 + r * phi_dot * phi_dot,
        )

    def inverse_terms(self, x1, x2, x_rate1, x_rate2) -> tuple:
        """theta = psi^-1(x) = D^-1(P^-1(x)) and its rate for the x-rate given:
        four floats. D_i^-1 where P^-1(x) lies in S2_i (D_i maps S2_i minus S1_i
        onto S2_i minus theta0_i), the identity elsewhere."""
        if self.output == "polar":
            c, s = math.cos(x1), math.sin(x1)
            y1, y2 = self.center[0] + x2 * c, self.center[1] + x2 * s
            w1, w2 = x_rate2 * c - x2 * x_rate1 * s, x_rate2 * s + x2 * x_rate1 * c
        else:
            y1, y2, w1, w2 = x1, x2, x_rate1, x_rate2
        for region in self.regions:
            phi, nu, phi_rate, nu_rate = _polar_of(region.theta0, y1, y2, w1, w2)
            if nu < region.k * mu_derivatives(region, phi)[0]:
                return psi_inverse_and_rate_terms(region, phi, nu, phi_rate, nu_rate)
        return y1, y2, w1, w2

    def inverse(self, x) -> np.ndarray:
        """theta = psi^-1(x)."""
        return np.array(self.inverse_terms(float(x[0]), float(x[1]), 0.0, 0.0)[:2])

    def output_terms(self, q1, q2, w1, w2) -> tuple:
        """P(theta) and its rate for theta moving at w: x_r of a reference
        theta_r (docs/reading.md, section 9: x_r = P(theta_r), so the arm follows
        D^-1(theta_r), the reference pushed out of every S1)."""
        if self.output == "identity":
            return q1, q2, w1, w2
        d1, d2 = q1 - self.center[0], q2 - self.center[1]
        if d1 == 0.0 and d2 == 0.0:
            raise ValueError(
                f"theta = ({q1}, {q2}) is theta0 = {self.center}, where phi is undefined"
            )
        return _polar_of(self.center, q1, q2, w1, w2)

    def output_acceleration(self, x1, x2, x_rate1, x_rate2) -> tuple[float, float]:
        """The second derivative of x_r = P(theta_r) along a straight theta_r
        (theta_r'' = 0, as the piecewise-linear reference between waypoints):
        h_P at (x_r, x_r'): 0 for the identity; for the polar map,
        phi'' = -2 r' phi' / r and r'' = r phi'^2."""
        if self.output == "identity":
            return 0.0, 0.0
        return -2.0 * x_rate2 * x_rate1 / x2, x2 * x_rate1 * x_rate1

    def values(self, theta, theta_dot):
        """(x, x_dot, J, h) as arrays."""
        t = self.terms(float(theta[0]), float(theta[1]), float(theta_dot[0]), float(theta_dot[1]))
        return np.array(t[0:2]), np.array(t[2:4]), np.array(t[4:8]).reshape(2, 2), np.array(t[8:10])

    def s1_ratio(self, theta) -> tuple[float, int]:
        """(min_i r_i / mu_i(phi_i), i): how far theta is from the nearest S1,
        in the plane of theta (< 1 inside that S1)."""
        best, index = math.inf, 0
        for i, region in enumerate(self.regions):
            d1, d2 = theta[0] - region.theta0[0], theta[1] - region.theta0[1]
            ratio = math.hypot(d1, d2) / mu(region, math.atan2(d2, d1))
            if ratio < best:
                best, index = ratio, i
        return best, index


def as_transform(region_or_transform) -> Transform:
    """A Transform from a JointSpaceRegion (the paper's psi), or the Transform
    or JointTransform (n joints) given."""
    if isinstance(region_or_transform, Transform | JointTransform):
        return region_or_transform
    return Transform((region_or_transform,))


def composed_terms(regions, theta, theta_dot, output: str = "polar"):
    """(x, J, h) of psi = P o D at (theta, theta_dot), as arrays."""
    x, _, J, h = Transform(regions, output).values(theta, theta_dot)
    return x, J, h


def composed_inverse(regions, x, output: str = "polar") -> np.ndarray:
    """theta = psi^-1(x) of psi = P o D."""
    return Transform(regions, output).inverse(x)


def psi_value(regions, theta, output: str = "polar"):
    """x = psi(theta) = P(D(theta)) from the definitions of docs/reading.md, section 3 and
    9, for any scalar type with sin, cos, tan, atan2 and sqrt (float or
    pydrake's AutoDiffXd): nu(r, phi) = k mu - (k mu / a2) tan(a2 (1 - r / (k mu)))
    in S2, D(theta) = theta0 + nu e_r there. Written apart from the closed
    forms of J and h, which the tests check against it."""
    from pydrake.math import atan2, cos, sin, sqrt, tan

    y = list(theta)
    for region in regions:
        d1, d2 = theta[0] - region.theta0[0], theta[1] - region.theta0[1]
        r = sqrt(d1 * d1 + d2 * d2)
        phi = atan2(d2, d1)
        u = phi - region.phi0
        m = region.a * region.b / sqrt((region.a * sin(u)) ** 2 + (region.b * cos(u)) ** 2)
        K = region.k * m
        if _value(r) < _value(K):
            a2 = solve_a2(region.k)
            nu = K - (K / a2) * tan(a2 * (1.0 - r / K))
            y = [region.theta0[0] + nu * cos(phi), region.theta0[1] + nu * sin(phi)]
            break
    if output == "identity":
        return y
    d1, d2 = y[0] - regions[0].theta0[0], y[1] - regions[0].theta0[1]
    return [atan2(d2, d1), sqrt(d1 * d1 + d2 * d2)]


def _value(v) -> float:
    return float(v.value()) if hasattr(v, "value") else float(v)
