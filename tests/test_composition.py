"""Several regions: psi = P o D (groundwork, not yet in the diagram). One region
with the polar output map is exactly the paper's psi; J and h against
differences for two regions, inside each S2 and outside both."""

import numpy as np
import pytest

from swerve.systems import region as R
from swerve.systems.composition import composed_terms, in_s2

PAPER = R.JointSpaceRegion()
SECOND = R.JointSpaceRegion(theta0=(-2.0, 2.2), a=0.5, b=0.2, phi0=0.3, k=1.6)


def test_one_region_is_the_papers_psi():
    rng = np.random.default_rng(0)
    for _ in range(200):
        theta = np.array(PAPER.theta0) + rng.uniform(-3, 3, 2)
        if R.in_s1(PAPER, theta):
            continue
        theta_dot = rng.uniform(-3, 3, 2)
        x, J, h = composed_terms([PAPER], theta, theta_dot)
        x0, _, J0, h0 = R.psi_jacobian_and_h(PAPER, theta, theta_dot)
        np.testing.assert_allclose(x, x0, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(J, J0, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(h, h0, rtol=1e-9, atol=1e-9)


def _samples(rng, region, inside, n=15):
    out = []
    while len(out) < n:
        theta = np.array(region.theta0) + rng.uniform(-2.5, 2.5, 2)
        if R.in_s1(region, theta) or in_s2(region, theta) != inside:
            continue
        out.append(theta)
    return out


@pytest.mark.parametrize("output", ["polar", "identity"])
def test_j_and_h_of_the_composition_against_differences(output):
    rng = np.random.default_rng(1)
    regions = [PAPER, SECOND]
    assert not any(in_s2(SECOND, q) for q in _samples(rng, PAPER, True, 50))
    points = _samples(rng, PAPER, True) + _samples(rng, SECOND, True) + _samples(rng, PAPER, False)
    for theta in points:
        theta_dot = rng.uniform(-2, 2, 2)

        def x_of(q, v=theta_dot):
            return composed_terms(regions, q, v, output)[0]

        x, J, h = composed_terms(regions, theta, theta_dot, output)
        e = 1e-6
        J_fd = np.column_stack(
            [(x_of(theta + e * c) - x_of(theta - e * c)) / (2 * e) for c in np.eye(2)]
        )
        np.testing.assert_allclose(J, J_fd, rtol=1e-5, atol=1e-6)
        e = 1e-4
        h_fd = (x_of(theta + e * theta_dot) - 2 * x + x_of(theta - e * theta_dot)) / e**2
        np.testing.assert_allclose(h, h_fd, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("output", ["polar", "identity"])
def test_the_inverse_undoes_psi_outside_every_s1(output):
    from swerve.systems.composition import composed_inverse

    rng = np.random.default_rng(2)
    regions = [PAPER, SECOND]
    for theta in (
        _samples(rng, PAPER, True) + _samples(rng, SECOND, True) + _samples(rng, PAPER, False)
    ):
        if R.in_s1(SECOND, theta):
            continue
        x = composed_terms(regions, theta, np.zeros(2), output)[0]
        np.testing.assert_allclose(composed_inverse(regions, x, output), theta, atol=1e-9)
