"""Independent closed forms from ../shared/SPEC.md, for the tests to compare against."""

import math

import numpy as np

L1 = 0.25
RHO1, RHO2, RHO3 = 2.55, 0.72, 2.60
D1, D2 = 0.2415, 0.2457


def mass_matrix(theta):
    """M(theta) of the paper's Section 4.1 (SPEC section 1)."""
    c2 = math.cos(theta[1])
    m12 = RHO2 + L1 * RHO3 * c2
    return np.array([[RHO1 + RHO2 + 2 * L1 * RHO3 * c2, m12], [m12, RHO2]])


def bias(theta, theta_dot):
    """k(theta, theta_dot): Coriolis, centrifugal and damping terms (SPEC section 1)."""
    s2 = math.sin(theta[1])
    w1, w2 = theta_dot
    return np.array(
        [
            -L1 * RHO3 * s2 * (w2 * w2 + 2 * w1 * w2) + D1 * w1,
            L1 * RHO3 * s2 * w1 * w1 + D2 * w2,
        ]
    )


def segment_point_distance(p, q, c):
    """Distance from point c to the segment p-q, in the plane."""
    p, q, c = (np.asarray(v, dtype=float) for v in (p, q, c))
    d = q - p
    t = np.clip(np.dot(c - p, d) / np.dot(d, d), 0.0, 1.0)
    return float(np.linalg.norm(p + t * d - c))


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
