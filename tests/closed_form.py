"""Independent closed forms of docs/reading.md, for the tests to compare against."""

import math

import numpy as np

L1 = 0.25
RHO1, RHO2, RHO3 = 2.55, 0.72, 2.60
D1, D2 = 0.2415, 0.2457


def mass_matrix(theta):
    """M(theta) of the paper's Section 4.1 (docs/reading.md, section 1)."""
    c2 = math.cos(theta[1])
    m12 = RHO2 + L1 * RHO3 * c2
    return np.array([[RHO1 + RHO2 + 2 * L1 * RHO3 * c2, m12], [m12, RHO2]])


def bias(theta, theta_dot):
    """k(theta, theta_dot): Coriolis, centrifugal and damping terms (docs/reading.md, section 1)."""
    s2 = math.sin(theta[1])
    w1, w2 = theta_dot
    return np.array(
        [
            -L1 * RHO3 * s2 * (w2 * w2 + 2 * w1 * w2) + D1 * w1,
            L1 * RHO3 * s2 * w1 * w1 + D2 * w2,
        ]
    )


def segment_nearest(p, q, c):
    """(t, distance): the point p + t (q - p), 0 <= t <= 1, of the segment
    p-q nearest the point c, and its distance from c (in the plane or 3D)."""
    p, q, c = (np.asarray(v, dtype=float) for v in (p, q, c))
    d = q - p
    t = float(np.clip(np.dot(c - p, d) / np.dot(d, d), 0.0, 1.0))
    return t, float(np.linalg.norm(p + t * d - c))


def segment_point_distance(p, q, c):
    """Distance from point c to the segment p-q."""
    return segment_nearest(p, q, c)[1]


def centre_line_clearance(theta, l1=0.25, l2=0.30, centre=(0.0, 0.70), pad=0.30):
    """The distance from the links' centre lines to the obstacle axis, minus pad."""
    elbow = np.array([l1 * math.cos(theta[0]), l1 * math.sin(theta[0])])
    tip = elbow + l2 * np.array([math.cos(theta[0] + theta[1]), math.sin(theta[0] + theta[1])])
    return (
        min(
            segment_point_distance((0.0, 0.0), elbow, centre),
            segment_point_distance(elbow, tip, centre),
        )
        - pad
    )


def feedback_scales_independent(region, x, x_dot, gamma):
    """s1, s2 of (28)-(32) written out again, with r's partials by central
    differences of swerve's inverse radius (an independent check of the
    closed-form partials and of the alpha, beta formulas)."""
    from swerve.systems import region as R

    phi, nu = x
    e = 1e-5
    r = lambda p, n: R.r_of_nu_derivatives(region, p, n).r  # noqa: E731
    r_phi = (r(phi + e, nu) - r(phi - e, nu)) / (2 * e)
    r_nu = (r(phi, nu + e) - r(phi, nu - e)) / (2 * e)
    r_nunu = (r(phi, nu + e) - 2 * r(phi, nu) + r(phi, nu - e)) / e**2
    m = R.mu(region, phi)
    k = region.k
    if nu >= k * m:
        r_nunu = 0.0
    alpha1 = math.exp(-1.2 * (k * m - nu) / m * math.sqrt(max(r_nunu, 0.0)))
    alpha2 = math.exp(-(k * m - nu) / (k * m) * math.sqrt(max(r_nunu, 0.0)))
    beta1 = gamma[0] if abs(x_dot[0]) > 1 else 0.0
    beta2 = gamma[1] if abs(x_dot[1]) > 1 else 0.0
    s1 = alpha1 * math.sqrt(r_phi**2 + 1) / r_nu + beta1 * (abs(x_dot[0]) - 1) ** 2
    s2 = alpha2 / r_nu + beta2 * (abs(x_dot[1]) - 1) ** 2
    return np.array([s1, s2])
