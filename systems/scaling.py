"""The time-scale transformations of the paper's Section 3, as plain functions.

Feedforward (Section 3.1, (16)-(19); SPEC section 4): the reference runs on its
own clock tau with dtau/dt = 1/s, where

    theta_d = psi^-1(x_r),  V = max_i |d theta_d,i / d tau|,  s = max(1, V / V_max).

Feedback (Section 3.2, (20)-(32); SPEC section 5): two state-dependent time
scales dt/dtau_i = s_i(x, x_dot) with

    s1 = alpha1 sqrt(r_phi^2 + 1) / r_nu + beta1 (|phi_dot| - 1)^2     (28), (30)
    s2 = alpha2 / r_nu + beta2 (|nu_dot| - 1)^2                        (29), (31)
    alpha1 = exp(-1.2 (k mu - nu) / mu sqrt(dr_nu/dnu))                (32)
    alpha2 = exp(-(k mu - nu) / (k mu) sqrt(dr_nu/dnu))

and, from the chain rule (the dots lost in (23)-(24)),

    a_i = s_i (grad_x s_i . x_dot) x_dot_i
    B   = diag(s_i^2 + 2 s_i beta_i (|x_dot_i| - 1) |x_dot_i|)

so that d^2 x_i / d tau_i^2 = a_i + (B x_ddot)_i (22).
"""

from __future__ import annotations

import math

import numpy as np

from swerve.systems.region import (
    JointSpaceRegion,
    psi_inverse_and_rate,
    psi_inverse_and_rate_terms,
    r_of_nu_derivatives,
)


def feedforward_scale_flat(region: JointSpaceRegion, phi_r, r_r, phi_rate, r_rate, vmax) -> float:
    """s of (19) from the reference (phi_r, r_r) and its tau-rate, as floats."""
    t = psi_inverse_and_rate_terms(region, phi_r, r_r, phi_rate, r_rate)
    return max(1.0, max(abs(t[2]), abs(t[3])) / vmax)


def feedforward_scale(region: JointSpaceRegion, x_r, x_r_rate_tau, vmax: float):
    """The feedforward time scale s of (19).

    Args:
        x_r: the reference (phi_r, r_r) at the current tau.
        x_r_rate_tau: d x_r / d tau.
        vmax: the joint-rate bound V_max, rad/s (> 0).

    Returns:
        (s, theta_d, theta_d_rate_tau): s >= 1, the deformed reference
        theta_d = psi^-1(x_r) and d theta_d / d tau.
    """
    s = feedforward_scale_flat(region, x_r[0], x_r[1], x_r_rate_tau[0], x_r_rate_tau[1], vmax)
    theta_d, theta_d_rate = psi_inverse_and_rate(region, x_r, x_r_rate_tau)
    return s, theta_d, theta_d_rate


def alpha_terms(region: JointSpaceRegion, phi: float, nu: float) -> tuple:
    """The x-dependent parts of s1, s2 and their gradients in x = (phi, nu).

    A1 = alpha1 sqrt(r_phi^2 + 1) / r_nu and A2 = alpha2 / r_nu, so that
    s_i = A_i + beta_i (|x_dot_i| - 1)^2. Returns
    (A1, A2, dA1/dphi, dA1/dnu, dA2/dphi, dA2/dnu); (1, 1, 0, 0, 0, 0)
    outside S2.
    """
    d = r_of_nu_derivatives(region, phi, nu)
    w = d.w
    if w <= 0.0:
        # Outside S2: r_phi = 0, r_nu = 1, dr_nu/dnu = 0, alpha1 = alpha2 = 1.
        return 1.0, 1.0, 0.0, 0.0, 0.0, 0.0
    k, a2, K = region.k, region.a2, d.K
    q = d.r_nu
    r_phi = d.r_phi
    sigma = math.sqrt(d.r_nunu)
    # Partials of w * sigma, written without dividing by sigma, which vanishes
    # on the boundary of S2: w / (2 sigma) = sqrt(w K / 2) / (2 a2 q).
    w_over_2sigma = math.sqrt(0.5 * w * K) / (2.0 * a2 * q)
    dws_phi = sigma * nu * d.K1 / (K * K) + w_over_2sigma * d.r_nunu_phi
    dws_nu = -sigma / K + w_over_2sigma * d.r_nunu_nu
    n2 = r_phi * r_phi + 1.0
    A1 = math.exp(-1.2 * k * w * sigma) * math.sqrt(n2) / q
    A2 = math.exp(-w * sigma) / q
    return (
        A1,
        A2,
        A1 * (-1.2 * k * dws_phi + r_phi * d.r_phi_phi / n2 - d.r_nu_phi / q),
        A1 * (-1.2 * k * dws_nu + r_phi * d.r_phi_nu / n2 - d.r_nunu / q),
        A2 * (-dws_phi - d.r_nu_phi / q),
        A2 * (-dws_nu - d.r_nunu / q),
    )


def feedback_terms_flat(region: JointSpaceRegion, phi, nu, phi_dot, nu_dot, g1, g2) -> tuple:
    """(s1, s2, a1, a2, B11, B22) of (22)-(32) from floats (the hot-path form)."""
    A1, A2, dA1_phi, dA1_nu, dA2_phi, dA2_nu = alpha_terms(region, phi, nu)
    abs1, abs2 = abs(phi_dot), abs(nu_dot)
    beta1 = g1 if abs1 > 1.0 else 0.0
    beta2 = g2 if abs2 > 1.0 else 0.0
    s1 = A1 + beta1 * (abs1 - 1.0) ** 2
    s2 = A2 + beta2 * (abs2 - 1.0) ** 2
    return (
        s1,
        s2,
        s1 * (dA1_phi * phi_dot + dA1_nu * nu_dot) * phi_dot,
        s2 * (dA2_phi * phi_dot + dA2_nu * nu_dot) * nu_dot,
        s1 * s1 + 2.0 * s1 * beta1 * (abs1 - 1.0) * abs1,
        s2 * s2 + 2.0 * s2 * beta2 * (abs2 - 1.0) * abs2,
    )


def feedback_scales(region: JointSpaceRegion, x, x_dot, gamma):
    """s = (s1, s2) of (28)-(32), their gradient in x, and beta of (30)-(31).

    Returns:
        (s, ds_dx, beta) with s a 2-vector, ds_dx the 2x2 matrix
        [d s_i / d x_j] (only the alpha-and-r part depends on x), beta a
        2-vector.
    """
    A1, A2, dA1_phi, dA1_nu, dA2_phi, dA2_nu = alpha_terms(region, x[0], x[1])
    beta = np.array(
        [gamma[0] if abs(x_dot[0]) > 1.0 else 0.0, gamma[1] if abs(x_dot[1]) > 1.0 else 0.0]
    )
    s = np.array([A1, A2]) + beta * (np.abs(x_dot) - 1.0) ** 2
    return s, np.array([[dA1_phi, dA1_nu], [dA2_phi, dA2_nu]]), beta


def feedback_terms(region: JointSpaceRegion, x, x_dot, gamma):
    """s, a and the diagonal of B for (22)-(25), from the state (x, x_dot).

    Returns:
        (s, a, B_diag), each a 2-vector.
    """
    t = feedback_terms_flat(region, x[0], x[1], x_dot[0], x_dot[1], gamma[0], gamma[1])
    return np.array(t[0:2]), np.array(t[2:4]), np.array(t[4:6])
