"""The time-scale transformations of the paper's Section 3, as plain functions.

Feedforward (Section 3.1, (16)-(19); docs/reading.md, section 4): the reference runs on its
own clock tau with dtau/dt = 1/s, where

    theta_d = psi^-1(x_r),  V = max_i |d theta_d,i / d tau|,  s = max(1, V / V_max).

Feedback (Section 3.2, (20)-(32); docs/reading.md, section 5): two state-dependent time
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

from swerve.systems.composition import Transform, as_transform
from swerve.systems.ellipsoid import EllipsoidRegion
from swerve.systems.jit import kernel
from swerve.systems.n_joint_kernels import governed_kernel_n, governed_scale_kernel
from swerve.systems.region import r_of_nu_kernel


def feedforward_scale_flat(transform: Transform | EllipsoidRegion, *reference_and_vmax) -> float:
    """s of (19) from the reference x_r and its tau-rate (2n floats), then
    V_max: ``feedforward_scale_flat(transform, *x_r, *x_r_rate, vmax)``.

    It needs only psi^-1 and its rate, so it holds for any psi = P o D and
    any number of joints (docs/reading.md, sections 9 and 11): ``transform``
    is a Transform or, for the paper's psi, its one region.
    """
    *reference, vmax = reference_and_vmax
    transform = as_transform(transform)
    t = transform.inverse_terms(*reference)
    return max(1.0, max(map(abs, t[transform.num_joints :])) / vmax)


def feedforward_scale(transform: Transform | EllipsoidRegion, x_r, x_r_rate_tau, vmax: float):
    """The feedforward time scale s of (19).

    Args:
        transform: psi (a Transform) or, for the paper's psi, its region.
        x_r: the reference (phi_r, r_r for the paper's psi) at the current tau.
        x_r_rate_tau: d x_r / d tau.
        vmax: the joint-rate bound V_max, rad/s (> 0).

    Returns:
        (s, theta_d, theta_d_rate_tau): s >= 1, the deformed reference
        theta_d = psi^-1(x_r) and d theta_d / d tau.
    """
    transform = as_transform(transform)
    reference = [*np.asarray(x_r, dtype=float).tolist(), *np.asarray(x_r_rate_tau).tolist()]
    s = feedforward_scale_flat(transform, *reference, vmax)
    t = transform.inverse_terms(*reference)
    n = transform.num_joints
    return s, np.array(t[:n]), np.array(t[n:])


ACCELERATION_STEP = 1e-6
"""s, the step in tau of the central difference that gives ds/dtau."""


def reference_acceleration(
    transform: Transform | EllipsoidRegion,
    reference,
    vmax: float,
    enabled: bool = True,
    s: float | None = None,
) -> tuple[float, float]:
    """The acceleration of the scaled reference x_ref(t) = x_r(tau(t)),
    dtau/dt = 1/s (16), s of (19), that the governed variant feeds forward:

        x_ref'' = (x_r'' / s - x_r' max(0, ds/dtau) / s^2) / s,

    the exact second derivative wherever eta is not releasing its clock
    (ds/dtau >= 0), and its geometric part x_r'' / s^2 where it is. x_r'' is
    taken along the straight theta_r between waypoints (Transform.
    output_acceleration), ds/dtau by a central difference of s along the
    reference (ACCELERATION_STEP). ``enabled=False`` (s = 1) gives x_r''.

    Why one-sided (docs/governed.md): where eta slows the reference (s
    rising) the reference decelerates, and without the feedforward the PD's
    lag, about x_ref'' / Kp, carries the arm ahead of the avoidance
    trajectory, into S1 when it passes close to it; that was measured. Where
    eta releases the clock (s falling back to 1 at a kink of max(1, V / V_max))
    the reference speeds up within milliseconds; feeding that forward asks
    the arm for an acceleration spike that drove the rate barrier to its cap
    (measured at V_max = 8), while lagging there leaves the arm behind the
    reference, on the side it came from.

    With the governed variant's feedback clock it is the second derivative
    per unit of the arm's scaled time. ``reference`` is (x_r, x_r'), four
    floats; ``s``, eta's scale there when the caller has it already.
    """
    transform = as_transform(transform)
    n = transform.num_joints
    x, v = list(reference[:n]), list(reference[n:])
    a = transform.output_acceleration(*x, *v)
    if not enabled:
        return tuple(a)
    h = ACCELERATION_STEP
    if s is None:
        s = feedforward_scale_flat(transform, *x, *v, vmax)
    ahead = feedforward_scale_flat(
        transform,
        *(xi + h * vi for xi, vi in zip(x, v, strict=True)),
        *(vi + h * ai for vi, ai in zip(v, a, strict=True)),
        vmax,
    )
    behind = feedforward_scale_flat(
        transform,
        *(xi - h * vi for xi, vi in zip(x, v, strict=True)),
        *(vi - h * ai for vi, ai in zip(v, a, strict=True)),
        vmax,
    )
    ds = max(0.0, (ahead - behind) / (2.0 * h))
    return tuple((ai / s - vi * ds / (s * s)) / s for ai, vi in zip(a, v, strict=True))


@kernel
def alpha_kernel(k, a2, nu, radius):
    """alpha_terms from the inverse radius's fields (r_of_nu_kernel's tuple,
    ``radius``) at (phi, nu), for the squeeze's k and a2."""
    _, r_phi, q, r_nunu, r_phi_phi, r_phi_nu, r_nu_phi, r_nunu_phi, r_nunu_nu, _, K, K1, w = radius
    if w <= 0.0:
        # Outside S2: r_phi = 0, r_nu = 1, dr_nu/dnu = 0, alpha1 = alpha2 = 1.
        return 1.0, 1.0, 0.0, 0.0, 0.0, 0.0
    sigma = math.sqrt(r_nunu)
    # Partials of w * sigma, written without dividing by sigma, which vanishes
    # on the boundary of S2: w / (2 sigma) = sqrt(w K / 2) / (2 a2 q).
    w_over_2sigma = math.sqrt(0.5 * w * K) / (2.0 * a2 * q)
    dws_phi = sigma * nu * K1 / (K * K) + w_over_2sigma * r_nunu_phi
    dws_nu = -sigma / K + w_over_2sigma * r_nunu_nu
    n2 = r_phi * r_phi + 1.0
    A1 = math.exp(-1.2 * k * w * sigma) * math.sqrt(n2) / q
    A2 = math.exp(-w * sigma) / q
    return (
        A1,
        A2,
        A1 * (-1.2 * k * dws_phi + r_phi * r_phi_phi / n2 - r_nu_phi / q),
        A1 * (-1.2 * k * dws_nu + r_phi * r_phi_nu / n2 - r_nunu / q),
        A2 * (-dws_phi - r_nu_phi / q),
        A2 * (-dws_nu - r_nunu / q),
    )


def alpha_terms(region: EllipsoidRegion, phi: float, nu: float) -> tuple:
    """The x-dependent parts of s1, s2 and their gradients in x = (phi, nu).

    A1 = alpha1 sqrt(r_phi^2 + 1) / r_nu and A2 = alpha2 / r_nu, so that
    s_i = A_i + beta_i (|x_dot_i| - 1)^2. Returns
    (A1, A2, dA1/dphi, dA1/dnu, dA2/dphi, dA2/dnu); (1, 1, 0, 0, 0, 0)
    outside S2.
    """
    radius = r_of_nu_kernel(*region.planar[2:], phi, nu)
    return alpha_kernel(region.k, region.a2, nu, radius)


@kernel
def feedback_kernel(k, a2, nu, radius, phi_dot, nu_dot, g1, g2):
    """feedback_terms_flat from the inverse radius's fields at (phi, nu)
    (r_of_nu_kernel's tuple, ``radius``), for the squeeze's k and a2: the
    compiled hot path. It takes the radius rather than calling
    r_of_nu_kernel, so that it calls only kernels of this module (numba's
    cache follows a kernel's own file, swerve.systems.jit)."""
    A1, A2, dA1_phi, dA1_nu, dA2_phi, dA2_nu = alpha_kernel(k, a2, nu, radius)
    abs1, abs2 = abs(phi_dot), abs(nu_dot)
    beta1 = g1 if abs1 > 1.0 else 0.0
    beta2 = g2 if abs2 > 1.0 else 0.0
    e1, e2 = abs1 - 1.0, abs2 - 1.0
    s1 = A1 + beta1 * (e1 * e1)
    s2 = A2 + beta2 * (e2 * e2)
    return (
        s1,
        s2,
        s1 * (dA1_phi * phi_dot + dA1_nu * nu_dot) * phi_dot,
        s2 * (dA2_phi * phi_dot + dA2_nu * nu_dot) * nu_dot,
        s1 * s1 + 2.0 * s1 * beta1 * e1 * abs1,
        s2 * s2 + 2.0 * s2 * beta2 * e2 * abs2,
    )


def feedback_terms_flat(region: EllipsoidRegion, phi, nu, phi_dot, nu_dot, g1, g2) -> tuple:
    """(s1, s2, a1, a2, B11, B22) of (22)-(32) from floats (the hot-path form)."""
    radius = r_of_nu_kernel(*region.planar[2:], phi, nu)
    return feedback_kernel(region.k, region.a2, nu, radius, phi_dot, nu_dot, g1, g2)


def feedback_scales(region: EllipsoidRegion, x, x_dot, gamma):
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


def feedback_terms(region: EllipsoidRegion, x, x_dot, gamma):
    """s, a and the diagonal of B for (22)-(25), from the state (x, x_dot).

    Returns:
        (s, a, B_diag), each a 2-vector.
    """
    t = feedback_terms_flat(region, x[0], x[1], x_dot[0], x_dot[1], gamma[0], gamma[1])
    return np.array(t[0:2]), np.array(t[2:4]), np.array(t[4:6])


# The rate-governed feedback time scale (Swerve's `governed` variant;
# docs/governed.md derives it; docs/reading.md, section 10, gives its q = 1/p form).
#
#     sigma = ||theta_dot||_p / V_max,   s = (1 - sigma^p)^(-q)
#
# one common scale s1 = s2 = s. In the scaled time theta' = s theta_dot, so
# ||theta'||_p / V_max = s sigma = s (1 - s^(-1/q))^(1/p), increasing in s from
# 0 at s = 1 to infinity: every finite theta' has one s, and sigma < 1 there.
# So |theta_dot_j| <= ||theta_dot||_p < V_max whatever psi, the reference or
# V_max. With g = ds/dtheta_dot and theta_ddot = J^-1 (x_ddot - h), the chain
# rule gives x'' = a + B x_ddot with
#
#     a = -s (g' J^-1 h) x_dot,    B = s^2 I + s x_dot (J^-T g)'.
#
# q = 1/p (the form first proposed) puts sigma within 1e-9 of 1 once s is about 10, where an
# error-controlled integrator steps past the barrier; q = 1 gives the same
# bound with sigma = 0.987 at s = 10 (docs/governed.md compares them).

GOVERNOR_P = 8
"""The p of the p-norm: ||theta_dot||_8 is within 9 % of max_j |theta_dot_j|."""

GOVERNOR_Q = 1.0
"""The barrier's exponent q of s = (1 - sigma^p)^(-q)."""

GOVERNOR_SIGMA_CAP = 1.0 - 1e-9
"""sigma is held below this; it can reach it only through model error or
discretisation (the summary reports when it does)."""


def governed_scale(
    theta_dot1, theta_dot2, vmax, p=GOVERNOR_P, q=GOVERNOR_Q, cap=GOVERNOR_SIGMA_CAP
):
    """(s, g1, g2, capped): the rate-governed time scale and its gradient
    g = ds/dtheta_dot, from the joint rates (floats).

    ds/dsigma = q p sigma^(p-1) s^((q+1)/q) and dsigma/dtheta_dot_j =
    sign(theta_dot_j) |theta_dot_j|^(p-1) / (V_max ||theta_dot||_p^(p-1)), so
    g_j = q p s^((q+1)/q) sign(theta_dot_j) |theta_dot_j / V_max|^(p-1) / V_max:
    smooth, and zero at rest. Where sigma is capped, s is constant (g = 0).
    """
    return governed_pair_kernel(theta_dot1, theta_dot2, vmax, p, q, cap)


@kernel
def governed_pair_kernel(theta_dot1, theta_dot2, vmax, p, q, cap):
    """governed_scale with every argument given: the compiled kernel (a
    default would be a constant numba folds, rounding otherwise)."""
    u1, u2 = abs(theta_dot1) / vmax, abs(theta_dot2) / vmax
    big = max(u1, u2)
    if big == 0.0:
        return 1.0, 0.0, 0.0, False
    # sigma^p without overflow: big^p ((u1/big)^p + (u2/big)^p).
    # Float exponents: pow, as Python raises a float to an int (swerve.systems.jit).
    fp = float(p)
    sigma_p = big**fp * ((u1 / big) ** fp + (u2 / big) ** fp) if big < 1e30 else math.inf
    cap_p = cap**fp
    if sigma_p >= cap_p:
        return (1.0 - cap_p) ** (-q), 0.0, 0.0, True
    s = (1.0 - sigma_p) ** (-q)
    c = q * p * s ** ((q + 1.0) / q) / vmax
    g1 = c * math.copysign(u1 ** (fp - 1.0), theta_dot1)
    g2 = c * math.copysign(u2 ** (fp - 1.0), theta_dot2)
    return s, g1, g2, False


def governed_capped_scale(p=GOVERNOR_P, q=GOVERNOR_Q, cap=GOVERNOR_SIGMA_CAP) -> float:
    """The s at which sigma is capped (reached only through model error or
    discretisation)."""
    return (1.0 - cap**p) ** (-q)


def governed_terms_flat(
    x_dot1, x_dot2, J11, J12, J21, J22, h1, h2, vmax, p=GOVERNOR_P, q=GOVERNOR_Q
) -> tuple:
    """(s1, s2, a1, a2, B11, B12, B21, B22) of the rate-governed time scale,
    from x_dot, J (row-major) and h of psi (floats; the hot-path form).

    Raises:
        ArithmeticError: J is singular.
    """
    terms = governed_kernel(x_dot1, x_dot2, J11, J12, J21, J22, h1, h2, vmax, p, q)
    det = terms[0]
    if not math.isfinite(det) or det == 0.0:
        raise ArithmeticError(f"the Jacobian of psi is singular (det J = {det})")
    return terms[1:]


@kernel
def governed_kernel(x_dot1, x_dot2, J11, J12, J21, J22, h1, h2, vmax, p, q):
    """(det J, then governed_terms_flat's eight terms): the compiled hot
    path; for a singular J (det J zero or not finite) the terms are zeros."""
    det = J11 * J22 - J12 * J21
    if not math.isfinite(det) or det == 0.0:
        return det, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # theta_dot = J^-1 x_dot.
    td1 = (J22 * x_dot1 - J12 * x_dot2) / det
    td2 = (J11 * x_dot2 - J21 * x_dot1) / det
    s, g1, g2, _ = governed_pair_kernel(td1, td2, vmax, p, q, GOVERNOR_SIGMA_CAP)
    # w = J^-T g, so that g' J^-1 y = w' y.
    w1 = (J22 * g1 - J21 * g2) / det
    w2 = (J11 * g2 - J12 * g1) / det
    gh = w1 * h1 + w2 * h2
    s2 = s * s
    return (
        det,
        s,
        s,
        -s * gh * x_dot1,
        -s * gh * x_dot2,
        s2 + s * x_dot1 * w1,
        s * x_dot1 * w2,
        s * x_dot2 * w1,
        s2 + s * x_dot2 * w2,
    )


def governed_scale_vector(theta_dot, vmax, p=GOVERNOR_P, q=GOVERNOR_Q, cap=GOVERNOR_SIGMA_CAP):
    """(s, g, capped) of governed_scale for any number of joints: the time
    scale and its gradient g = ds/dtheta_dot (an array)."""
    return governed_scale_kernel(np.asarray(theta_dot, dtype=float), vmax, p, q, cap)


def governed_terms(x_dot, J, h, vmax, p=GOVERNOR_P, q=GOVERNOR_Q) -> tuple:
    """(s, a, B) of the rate-governed time scale for any number of joints,
    from x_dot, J and h of psi (arrays): the n-joint form of
    governed_terms_flat, a = -s (g' J^-1 h) x_dot, B = s^2 I + s x_dot (J^-T g)'.

    Raises:
        ArithmeticError: J is singular.
    """
    x_dot, J, h = (np.ascontiguousarray(v, dtype=float) for v in (x_dot, J, h))
    det, s, a, B = governed_kernel_n(x_dot, J, h, vmax, p, q, GOVERNOR_SIGMA_CAP)
    if not math.isfinite(det) or det == 0.0:
        raise ArithmeticError(f"the Jacobian of psi is singular (det J = {det})")
    return s, a, B


def governed_wire_terms(x_dot, linearization, vmax, p=GOVERNOR_P, q=GOVERNOR_Q) -> tuple:
    """(s, ..., s, a, B row-major) of the governed scale for psi's rate
    x_dot (n) and its linearization wire (J row-major, h): the block's
    output. Two coordinates take the closed-form 2 x 2 kernel
    (governed_terms_flat), any other number the linear-algebra form."""
    n = len(x_dot)
    if n == 2:  # the 2 x 2 kernel, bit for bit as the paper's arm's figures were made
        return governed_terms_flat(*x_dot.tolist(), *linearization.tolist(), vmax, p, q)
    s, a, B = governed_terms(
        x_dot, linearization[: n * n].reshape(n, n), linearization[n * n :], vmax, p, q
    )
    return ((s,) * n) + tuple(a.tolist()) + tuple(B.ravel().tolist())
