"""The compiled kernels in n joints (swerve.systems.jit): the squeeze D, the
governed scale and the linearized acceleration.

The math of swerve.systems.ellipsoid (its docstring derives D),
swerve.systems.scaling (the governed scale) and swerve.systems.control
(u_theta), as kernels of float arrays: a region is passed as its centre
theta0, L, P = L+ L, k and a2. ``squeeze_kernel`` serves AutoDiffXd as well
(its ``.py_func``, through ellipsoid.squeeze_terms, which the tests
differentiate); the others are the hot path of the controller in n joints.

Every kernel here calls only kernels of this module: numba's on-disk cache
of a kernel is renewed when its own file changes, not when the file of a
kernel it calls does. Powers are written as products, so that the compiled
kernel and the function as written round alike (LLVM turns x ** 2.0 into
x * x); a linear solve of non-finite values gives NaN, as numpy's does,
where numba's would raise.
"""

from __future__ import annotations

import numpy as np

from swerve.systems.jit import kernel


@kernel
def finite_solve(A, b):
    """np.linalg.solve(A, b), or NaN where A or b is not finite (numpy's
    answer there; numba's solve raises)."""
    if not (np.isfinite(A).all() and np.isfinite(b).all()):
        return np.full(len(b), np.nan)
    return np.linalg.solve(A, b)


@kernel
def finite_det(A):
    """np.linalg.det(A), or NaN where A is not finite."""
    if not np.isfinite(A).all():
        return np.nan
    return np.linalg.det(A)


@kernel
def normalised(k, a2, rho):
    """(n, n', n'') of n(rho) = k - (k / a2) tan(a2 (1 - rho / k))."""
    u = a2 * (1.0 - rho / k)
    t = np.tan(u)
    sec2 = 1.0 + t * t
    return k - (k / a2) * t, sec2, -(2.0 * a2 / k) * sec2 * t


@kernel
def squeeze_kernel(theta0, L, P, theta, theta_dot, rho, nu, nu1, nu2):
    """squeeze_terms at rho = rho(theta) in (0, k), with (nu, nu1, nu2) =
    normalised_squeeze there, for the region (theta0, L, P = L+ L):
    compiled for float arrays, as written for AutoDiffXd."""
    w = theta - theta0
    w_par = P @ w
    f = nu / rho
    f1 = (nu1 * rho - nu) / (rho * rho)
    f2 = nu2 / rho - 2.0 * (nu1 * rho - nu) / (rho * rho * rho)
    grad = L.T @ (L @ w) / rho
    J = np.eye(len(theta)) - P + f * P + np.outer(f1 * w_par, grad)
    rho_dot = grad @ theta_dot
    Lv = L @ theta_dot
    h = (
        2.0 * f1 * rho_dot * (P @ theta_dot)
        + (f2 * rho_dot * rho_dot + f1 * ((Lv @ Lv) / rho - rho_dot * rho_dot / rho)) * w_par
    )
    return theta0 + (w - w_par) + f * w_par, J, h


@kernel
def unsqueeze_kernel(theta0, L, P, k, a2, y):
    """unsqueeze for the region (theta0, L, P, k, a2)."""
    z = y - theta0
    t = rho_kernel(theta0, L, y)  # = |L P z| = n(rho)
    if t >= k:
        return y
    if t == 0.0:
        raise ValueError("theta0 is the image of S1's whole boundary: D^-1 is undefined there")
    rho = k * (1.0 - np.arctan(a2 * (k - t) / k) / a2)
    z_par = P @ z
    return theta0 + (z - z_par) + (rho / t) * z_par


@kernel
def inverse_rate_kernel(theta0, L, P, k, a2, y, y_rate):
    """(theta = D^-1(y), its rate J^-1 y_rate) for the region (theta0, L, P,
    k, a2), y inside S2 and off theta0: what psi^-1 needs in the hot path."""
    theta = unsqueeze_kernel(theta0, L, P, k, a2, y)
    rho = rho_kernel(theta0, L, theta)
    if rho >= k:
        return theta, y_rate
    nu, nu1, nu2 = normalised(k, a2, rho)
    _, J, _ = squeeze_kernel(theta0, L, P, theta, np.zeros(len(y)), rho, nu, nu1, nu2)
    return theta, finite_solve(J, y_rate)


@kernel
def squeezes_flat(centers, Ls, Ps, ks, a2s, theta, theta_dot):
    """(i, (y, y_dot = J theta_dot, J row-major, h)) of D at (theta,
    theta_dot) for the regions of centres ``centers``, matrices ``Ls``,
    projections ``Ps`` and constants ``ks``, ``a2s`` (tuples, one entry per
    region): D of the first region whose S2 holds theta, i its index (-1:
    none holds it, D is the identity; -2 - i: theta is region i's theta0,
    where D is undefined). One flat array of n (n + 3) floats, as psi's
    terms: the compiled hot path of Transform in n joints."""
    n = len(theta)
    out = np.empty(n * (n + 3))
    for i in range(len(ks)):
        rho = rho_kernel(centers[i], Ls[i], theta)
        if rho < ks[i]:
            if rho <= 0.0:
                return -2 - i, out
            nu, nu1, nu2 = normalised(ks[i], a2s[i], rho)
            y, J, h = squeeze_kernel(centers[i], Ls[i], Ps[i], theta, theta_dot, rho, nu, nu1, nu2)
            out[:n] = y
            out[n : 2 * n] = J @ theta_dot
            out[2 * n : 2 * n + n * n] = J.ravel()
            out[2 * n + n * n :] = h
            return i, out
    out[:n] = theta
    out[n : 2 * n] = theta_dot
    out[2 * n : 2 * n + n * n] = np.eye(n).ravel()
    out[2 * n + n * n :] = 0.0
    return -1, out


@kernel
def unsqueezes_flat(centers, Ls, Ps, ks, a2s, y, y_rate):
    """(i, (theta = D^-1(y), its rate)) for the regions as in squeezes_flat:
    D_i^-1 of the first region whose S2 holds y (i = -1: the identity;
    -2 - i: y is region i's theta0, the image of S1's boundary, where D^-1
    is undefined). One flat array of 2n floats."""
    n = len(y)
    out = np.empty(2 * n)
    for i in range(len(ks)):
        t = rho_kernel(centers[i], Ls[i], y)
        if t < ks[i]:
            if t == 0.0:
                return -2 - i, out
            theta, rate = inverse_rate_kernel(centers[i], Ls[i], Ps[i], ks[i], a2s[i], y, y_rate)
            out[:n] = theta
            out[n:] = rate
            return i, out
    out[:n] = y
    out[n:] = y_rate
    return -1, out


@kernel
def rho_kernel(theta0, L, theta):
    """rho(theta) = |L (theta - theta0)| of float arrays."""
    v = L @ (theta - theta0)
    return np.sqrt(v @ v)


@kernel
def governed_scale_kernel(theta_dot, vmax, p, q, cap):
    """(s, g, capped) of the rate-governed time scale of a float array of
    joint rates (swerve.systems.scaling.governed_scale_vector)."""
    u = np.abs(theta_dot) / vmax
    big = u.max() if len(u) else 0.0
    if big == 0.0:
        return 1.0, np.zeros_like(theta_dot), False
    fp = float(p)  # float exponents, as in governed_scale
    sigma_p = big**fp * np.sum((u / big) ** fp) if big < 1e30 else np.inf
    cap_p = cap**fp
    if sigma_p >= cap_p:
        return (1.0 - cap_p) ** (-q), np.zeros_like(theta_dot), True
    s = (1.0 - sigma_p) ** (-q)
    g = q * p * s ** ((q + 1.0) / q) / vmax * np.sign(theta_dot) * u ** (fp - 1.0)
    return s, g, False


@kernel
def governed_kernel_n(x_dot, J, h, vmax, p, q, cap):
    """(det J, then (s, a, B) of swerve.systems.scaling.governed_terms) of
    float arrays; for a singular J (det J zero or not finite) nothing else
    is computed."""
    n = len(x_dot)
    det = finite_det(J)
    if not np.isfinite(det) or det == 0.0:
        return det, 1.0, np.zeros(n), np.eye(n)
    s, g, _ = governed_scale_kernel(finite_solve(J, x_dot), vmax, p, q, cap)
    w = finite_solve(np.ascontiguousarray(J.T), g)
    return det, s, -s * (w @ h) * x_dot, s * s * np.eye(n) + s * np.outer(x_dot, w)


@kernel
def acceleration_kernel(v, a, B, J, h):
    """(det B, det J, u_theta = J^-1 (B^-1 (v - a) - h)) of float arrays
    (swerve.systems.control.linearized_acceleration); u is not computed
    (zeros) where B or J is singular."""
    det_b, det_j = finite_det(B), finite_det(J)
    if not (np.isfinite(det_b) and np.isfinite(det_j)) or det_b == 0.0 or det_j == 0.0:
        return det_b, det_j, np.zeros(len(v))
    return det_b, det_j, finite_solve(J, finite_solve(B, v - a) - h)
