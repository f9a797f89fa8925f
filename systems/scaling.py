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

from swerve.systems.region import JointSpaceRegion, psi_inverse_and_rate, r_of_nu_derivatives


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
    theta_d, theta_d_rate = psi_inverse_and_rate(region, x_r, x_r_rate_tau)
    V = max(abs(theta_d_rate[0]), abs(theta_d_rate[1]))
    return max(1.0, V / vmax), theta_d, theta_d_rate


def feedback_scales(region: JointSpaceRegion, x, x_dot, gamma):
    """s = (s1, s2) of (28)-(32), their gradient in x, and beta of (30)-(31).

    Returns:
        (s, ds_dx, beta) with s a 2-vector, ds_dx the 2x2 matrix
        [d s_i / d x_j] (only the alpha-and-r part depends on x), beta a
        2-vector.
    """
    phi, nu = x[0], x[1]
    d = r_of_nu_derivatives(region, phi, nu)
    g1, g2 = gamma
    beta1 = g1 if abs(x_dot[0]) > 1.0 else 0.0
    beta2 = g2 if abs(x_dot[1]) > 1.0 else 0.0
    rate1 = beta1 * (abs(x_dot[0]) - 1.0) ** 2
    rate2 = beta2 * (abs(x_dot[1]) - 1.0) ** 2
    w = d["w"]
    if w <= 0.0:
        # Outside S2: r_phi = 0, r_nu = 1, dr_nu/dnu = 0, alpha1 = alpha2 = 1.
        s = np.array([1.0 + rate1, 1.0 + rate2])
        return s, np.zeros((2, 2)), np.array([beta1, beta2])
    k, a2, K = region.k, region.a2, d["K"]
    q = d["r_nu"]
    r_phi = d["r_phi"]
    sigma = math.sqrt(d["r_nunu"])
    # Partials in (phi, nu) of w, q, r_phi and w * sigma. The last is written
    # without dividing by sigma, which vanishes on the boundary of S2:
    # w / (2 sigma) = sqrt(w K / 2) / (2 a2 q).
    dw = (nu * d["K1"] / (K * K), -1.0 / K)
    dq = (d["r_nu_phi"], d["r_nunu"])
    dr_phi = (d["r_phi_phi"], d["r_phi_nu"])
    w_over_2sigma = math.sqrt(0.5 * w * K) / (2.0 * a2 * q)
    dnunu = (d["r_nunu_phi"], d["r_nunu_nu"])
    dwsigma = tuple(sigma * dw[j] + w_over_2sigma * dnunu[j] for j in range(2))
    E1 = -1.2 * k * w * sigma
    E2 = -w * sigma
    n2 = r_phi * r_phi + 1.0
    A1 = math.exp(E1) * math.sqrt(n2) / q
    A2 = math.exp(E2) / q
    ds_dx = np.array(
        [
            [A1 * (-1.2 * k * dwsigma[j] + r_phi * dr_phi[j] / n2 - dq[j] / q) for j in range(2)],
            [A2 * (-dwsigma[j] - dq[j] / q) for j in range(2)],
        ]
    )
    s = np.array([A1 + rate1, A2 + rate2])
    return s, ds_dx, np.array([beta1, beta2])


def feedback_terms(region: JointSpaceRegion, x, x_dot, gamma):
    """s, a and the diagonal of B for (22)-(25), from the state (x, x_dot).

    Returns:
        (s, a, B_diag), each a 2-vector.
    """
    s, ds_dx, beta = feedback_scales(region, x, x_dot, gamma)
    grad_dot = ds_dx @ np.asarray(x_dot, dtype=float)
    a = s * grad_dot * x_dot
    abs_rate = np.abs(x_dot)
    B_diag = s * s + 2.0 * s * beta * (abs_rate - 1.0) * abs_rate
    return s, a, B_diag
