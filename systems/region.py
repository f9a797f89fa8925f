"""The paper's closed forms of psi for an ellipse in two joints.

Plain functions of floats, no Drake: the math of the paper's Section 2.2 as
read in docs/reading.md, section 3, for an EllipsoidRegion whose ``ellipse``
is (a, b, phi0) (two joints, rank 2). They are the 2 x 2 kernels of psi: the
same squeeze as swerve.systems.ellipsoid's for any region (rho = r / mu(phi)),
written in the paper's polar form, bit for bit as the paper's figures were
made.

    phi = atan2(theta2 - theta02, theta1 - theta01)                  (8)
    r   = |theta - theta0|                                           (9)
    psi0(theta) = (phi, r)                                           (10)
    mu(phi) = a b / sqrt(a^2 sin^2(phi - phi0) + b^2 cos^2(phi - phi0))  (35)
    nu(r, phi) = k mu - (k mu / a2) tan(a2 (1 - r / (k mu)))  for r < k mu,
                 r                                           for r >= k mu
    psi(theta) = (phi, nu(r, phi))                                   (14)

with a2 the root of tan(a2 (1 - 1/k)) = a2, which makes nu satisfy (13) and be
C2 at r = k mu (the printed (Step 3) formula does not; see docs/reading.md, section 3).
J = d psi / d theta and h_i = theta_dot' H_i theta_dot (6) are in closed form.

S1 (the obstacle, r <= mu) and S2 (the deformation domain, r < k mu) are
star-shaped about theta0. Inside S1, nu is negative and blows up at
r = k mu (1 - pi / (2 a2)); the controller keeps the arm out of S1, so the
formulas are only evaluated there if the arm is pushed in by force.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from swerve.systems.ellipsoid import EllipsoidRegion
from swerve.systems.jit import kernel


@kernel
def mu_kernel(a, b, phi0, phi):
    """mu(phi) of (35) and its first and second derivatives in phi, for the
    ellipse (a, b, phi0)."""
    d = phi - phi0
    sd, cd = math.sin(d), math.cos(d)
    D = a * a * sd * sd + b * b * cd * cd
    D1 = (a * a - b * b) * math.sin(2.0 * d)
    D2 = 2.0 * (a * a - b * b) * math.cos(2.0 * d)
    ab = a * b
    mu = ab / math.sqrt(D)
    mu1 = -0.5 * ab * D1 * D**-1.5
    mu2 = -0.5 * ab * (D2 * D**-1.5 - 1.5 * D1 * D1 * D**-2.5)
    return mu, mu1, mu2


def mu_derivatives(region: EllipsoidRegion, phi: float) -> tuple[float, float, float]:
    """mu(phi) of (35) and its first and second derivatives in phi."""
    a, b, phi0 = region.ellipse
    return mu_kernel(a, b, phi0, phi)


def mu(region: EllipsoidRegion, phi: float) -> float:
    """The boundary radius mu(phi) of S1 (35), rad."""
    return mu_derivatives(region, phi)[0]


def wrap_angle(angle: float) -> float:
    """Wraps an angle to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def psi0(region: EllipsoidRegion, theta) -> np.ndarray:
    """The polar map (10): theta -> (phi, r) about theta0."""
    d1 = theta[0] - region.theta0[0]
    d2 = theta[1] - region.theta0[1]
    return np.array([math.atan2(d2, d1), math.hypot(d1, d2)])


def psi0_jacobian(region: EllipsoidRegion, theta) -> np.ndarray:
    """d psi0 / d theta, the 2x2 Jacobian of the polar map (10)."""
    d1 = theta[0] - region.theta0[0]
    d2 = theta[1] - region.theta0[1]
    r2 = d1 * d1 + d2 * d2
    r = math.sqrt(r2)
    return np.array([[-d2 / r2, d1 / r2], [d1 / r, d2 / r]])


@kernel
def nu_kernel(a, b, phi0, k, a2, r, phi):
    """nu(r, phi) and its partial derivatives for the ellipse (a, b, phi0)
    and the squeeze's k, a2: (nu, nu_r, nu_phi, nu_rr, nu_rphi, nu_phiphi)."""
    m, m1, m2 = mu_kernel(a, b, phi0, phi)
    K, K1, K2 = k * m, k * m1, k * m2
    if r >= K:
        return r, 1.0, 0.0, 0.0, 0.0, 0.0
    u = 1.0 - r / K
    T = math.tan(a2 * u)
    S = 1.0 + T * T
    du_dphi = r * K1 / (K * K)
    nu = K - (K / a2) * T
    nu_r = S
    nu_rr = -2.0 * a2 * T * S / K
    n2 = 1.0 - T / a2 - S * r / K
    nu_phi = K1 * n2
    nu_rphi = 2.0 * a2 * T * S * du_dphi
    nu_phiphi = K2 * n2 - K1 * r * nu_rphi / K
    return nu, nu_r, nu_phi, nu_rr, nu_rphi, nu_phiphi


def nu_derivatives(region: EllipsoidRegion, r: float, phi: float):
    """nu(r, phi) and its partial derivatives.

    Returns (nu, nu_r, nu_phi, nu_rr, nu_rphi, nu_phiphi).
    """
    return nu_kernel(*region.planar[2:], r, phi)


def psi(region: EllipsoidRegion, theta) -> np.ndarray:
    """The coordinate transformation (14): theta -> x = (phi, nu)."""
    phi, r = psi0(region, theta)
    return np.array([phi, nu_derivatives(region, r, phi)[0]])


@kernel
def psi_kernel(t01, t02, a, b, phi0, k, a2, q1, q2, v1, v2):
    """psi_terms of the region whose parameters (EllipsoidRegion.planar) are
    (t01, t02, a, b, phi0, k, a2): the compiled hot path."""
    d1 = q1 - t01
    d2 = q2 - t02
    r2 = d1 * d1 + d2 * d2
    r = math.sqrt(r2)
    phi = math.atan2(d2, d1)
    # Gradients of the polar coordinates.
    gphi1, gphi2 = -d2 / r2, d1 / r2
    gr1, gr2 = d1 / r, d2 / r
    phi_dot = gphi1 * v1 + gphi2 * v2
    r_dot = gr1 * v1 + gr2 * v2
    # Second-order terms of the polar map at theta_ddot = 0:
    # theta_dot' H_r theta_dot = r phi_dot^2, theta_dot' H_phi theta_dot = -2 r_dot phi_dot / r.
    hr = r * phi_dot * phi_dot
    hphi = -2.0 * r_dot * phi_dot / r
    nu, nu_r, nu_phi, nu_rr, nu_rphi, nu_phiphi = nu_kernel(a, b, phi0, k, a2, r, phi)
    return (
        phi,
        nu,
        phi_dot,
        nu_r * r_dot + nu_phi * phi_dot,
        gphi1,
        gphi2,
        nu_r * gr1 + nu_phi * gphi1,
        nu_r * gr2 + nu_phi * gphi2,
        hphi,
        nu_rr * r_dot * r_dot
        + 2.0 * nu_rphi * r_dot * phi_dot
        + nu_phiphi * phi_dot * phi_dot
        + nu_r * hr
        + nu_phi * hphi,
    )


def psi_terms(region: EllipsoidRegion, q1: float, q2: float, v1: float, v2: float) -> tuple:
    """x, x_dot, J (row-major) and h of psi at theta = (q1, q2), theta_dot = (v1, v2).

    The hot-path form of psi_jacobian_and_h: floats in, a flat tuple of ten
    floats out (phi, nu, phi_dot, nu_dot, J11, J12, J21, J22, h1, h2).
    """
    return psi_kernel(*region.planar, q1, q2, v1, v2)


def psi_jacobian_and_h(region: EllipsoidRegion, theta, theta_dot):
    """x = psi(theta), x_dot = J theta_dot, J = d psi/d theta, and h of (6).

    h_i = theta_dot' H_i theta_dot with H_i the Hessian of psi_i, so that
    x_ddot = J theta_ddot + h. Returns (x, x_dot, J, h) as arrays.
    """
    t = psi_terms(region, theta[0], theta[1], theta_dot[0], theta_dot[1])
    return np.array(t[0:2]), np.array(t[2:4]), np.array(t[4:8]).reshape(2, 2), np.array(t[8:10])


class InverseRadius(NamedTuple):
    """r(phi, nu) of the inverse map and the partials the time scaling needs."""

    r: float
    r_phi: float
    r_nu: float
    r_nunu: float
    r_phi_phi: float
    r_phi_nu: float
    r_nu_phi: float
    r_nunu_phi: float
    r_nunu_nu: float
    mu: float
    K: float
    K1: float
    w: float


@kernel
def r_of_nu_kernel(a, b, phi0, k, a2, phi, nu):
    """The fields of InverseRadius, as a flat tuple, for the ellipse
    (a, b, phi0) and the squeeze's k, a2."""
    m, m1, m2 = mu_kernel(a, b, phi0, phi)
    K, K1, K2 = k * m, k * m1, k * m2
    if nu >= K:
        return (nu, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m, K, K1, 0.0)
    w = 1.0 - nu / K
    dw_dnu = -1.0 / K
    dw_dphi = nu * K1 / (K * K)
    g = math.atan(a2 * w) / a2
    q = 1.0 / (1.0 + a2 * a2 * w * w)  # g'(w), and r_nu
    p = 2.0 * a2 * a2 * w * q * q  # -dq/dw
    dp_dw = 2.0 * a2 * a2 * (q * q - 2.0 * w * q * p)
    r = K * (1.0 - g)
    mm = 1.0 - g - q * nu / K
    r_phi = K1 * mm
    r_nu = q
    r_nunu = p / K
    dq_dphi = -p * dw_dphi
    r_phi_nu = -K1 * nu * r_nunu / K
    r_phi_phi = K2 * mm - K1 * dq_dphi * nu / K
    r_nunu_nu = dp_dw * dw_dnu / K
    r_nunu_phi = dp_dw * dw_dphi / K - p * K1 / (K * K)
    return (
        r,
        r_phi,
        r_nu,
        r_nunu,
        r_phi_phi,
        r_phi_nu,
        dq_dphi,
        r_nunu_phi,
        r_nunu_nu,
        m,
        K,
        K1,
        w,
    )


def r_of_nu_derivatives(region: EllipsoidRegion, phi: float, nu: float) -> InverseRadius:
    """The inverse radius r(phi, nu) and what the time scaling needs of it.

    r(phi, nu) = k mu (1 - arctan(a2 (1 - nu / (k mu))) / a2) for nu < k mu,
    r = nu beyond (docs/reading.md, section 3). Returns an InverseRadius: r, r_phi, r_nu,
    r_nunu and the partials of r_phi, r_nu and r_nunu in phi and nu
    (r_phi_phi, r_phi_nu, r_nu_phi, r_nunu_phi, r_nunu_nu; r_nu_nu is
    r_nunu), plus mu, K = k mu, K1 = dK/dphi and w = 1 - nu / (k mu) (0
    outside S2).
    """
    return InverseRadius(*r_of_nu_kernel(*region.planar[2:], phi, nu))


def psi_inverse(region: EllipsoidRegion, x) -> np.ndarray:
    """psi^-1(x): theta0 + r(phi, nu) (cos phi, sin phi)."""
    phi, nu = x[0], x[1]
    r = r_of_nu_derivatives(region, phi, nu).r
    return np.array([region.theta0[0] + r * math.cos(phi), region.theta0[1] + r * math.sin(phi)])


@kernel
def inverse_kernel(t01, t02, a, b, phi0, k, a2, phi, nu, phi_rate, nu_rate):
    """psi_inverse_and_rate_terms of the region whose parameters
    (EllipsoidRegion.planar) are (t01, t02, a, b, phi0, k, a2): the
    compiled hot path. From the first-order part of the inverse radius,
    (r, r_phi, r_nu)."""
    m, m1, _ = mu_kernel(a, b, phi0, phi)
    K, K1 = k * m, k * m1
    if nu >= K:
        r, r_phi, r_nu = nu, 0.0, 1.0
    else:
        w = 1.0 - nu / K
        g = math.atan(a2 * w) / a2
        q = 1.0 / (1.0 + a2 * a2 * w * w)
        r, r_phi, r_nu = K * (1.0 - g), K1 * (1.0 - g - q * nu / K), q
    c, s = math.cos(phi), math.sin(phi)
    r_rate = r_phi * phi_rate + r_nu * nu_rate
    return (
        t01 + r * c,
        t02 + r * s,
        r_rate * c - r * s * phi_rate,
        r_rate * s + r * c * phi_rate,
    )


def psi_inverse_and_rate_terms(region: EllipsoidRegion, phi, nu, phi_rate, nu_rate) -> tuple:
    """theta = psi^-1(phi, nu) and its rate, as four floats (hot-path form)."""
    return inverse_kernel(*region.planar, phi, nu, phi_rate, nu_rate)


def psi_inverse_and_rate(region: EllipsoidRegion, x, x_rate):
    """theta = psi^-1(x) and its rate d psi^-1/dx . x_rate.

    Uses the closed-form partials of the inverse map, so no 2x2 inverse of J
    is needed: d theta/d phi = r_phi e_r + r e_phi, d theta/d nu = r_nu e_r.
    """
    t = psi_inverse_and_rate_terms(region, x[0], x[1], x_rate[0], x_rate[1])
    return np.array(t[:2]), np.array(t[2:])


def in_s1(region: EllipsoidRegion, theta) -> bool:
    """True when theta is in the closed obstacle region S1 (r <= mu(phi))."""
    phi, r = psi0(region, theta)
    return r <= mu(region, phi)


def in_s2(region: EllipsoidRegion, theta) -> bool:
    """theta strictly inside S2 (r < k mu(phi)) of the region, in the plane."""
    d1, d2 = theta[0] - region.theta0[0], theta[1] - region.theta0[1]
    return math.hypot(d1, d2) < region.k * mu(region, math.atan2(d2, d1))
