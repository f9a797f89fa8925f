"""Several regions: psi = P o D (docs/reading.md, section 9). One region with the polar
output map is exactly the paper's psi; J against AutoDiffXd and h against
AutoDiffXd Jacobians for two regions, inside each S2 and outside both; the
inverse; eta for any psi."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from swerve.systems import region as R
from swerve.systems.composition import (
    Transform,
    composed_inverse,
    composed_terms,
    psi_value,
)
from swerve.systems.ellipsoid import PAPER_REGION, EllipsoidRegion
from swerve.systems.scaling import feedforward_scale
from swerve.systems.time_scaling import FeedforwardTimeScaling

PAPER = PAPER_REGION
SECOND = EllipsoidRegion(theta0=(-2.0, 2.2), a=0.5, b=0.2, phi0=0.3, k=1.6)
REGIONS = (PAPER, SECOND)


def test_one_region_is_the_papers_psi():
    """The fast path is psi_terms itself; the general composition (D then P,
    called through the class) gives the same numbers."""
    rng = np.random.default_rng(0)
    paper = Transform((PAPER,))
    assert paper.is_paper
    for _ in range(200):
        theta = np.array(PAPER.theta0) + rng.uniform(-3, 3, 2)
        if R.in_s1(PAPER, theta):
            continue
        theta_dot = rng.uniform(-3, 3, 2)
        args = (*theta.tolist(), *theta_dot.tolist())
        assert paper.terms(*args) == R.psi_terms(PAPER, *args)
        np.testing.assert_allclose(
            Transform.terms(paper, *args), R.psi_terms(PAPER, *args), rtol=1e-9, atol=1e-9
        )


def _samples(rng, region, inside, n=15):
    out = []
    while len(out) < n:
        theta = np.array(region.theta0) + rng.uniform(-2.5, 2.5, 2)
        if any(R.in_s1(r, theta) for r in REGIONS) or R.in_s2(region, theta) != inside:
            continue
        if not inside and any(R.in_s2(r, theta) for r in REGIONS):
            continue
        out.append(theta)
    return out


def _points(seed):
    rng = np.random.default_rng(seed)
    return _samples(rng, PAPER, True) + _samples(rng, SECOND, True) + _samples(rng, PAPER, False)


def _autodiff_jacobian(output, theta):
    x = psi_value(REGIONS, InitializeAutoDiff(np.asarray(theta)).ravel(), output)
    return ExtractGradient(np.array(x))


def test_the_regions_are_disjoint():
    from swerve.systems.fit import overlap

    assert not overlap(PAPER, PAPER.k, SECOND, SECOND.k)


@pytest.mark.parametrize("output", ["polar", "identity"])
def test_j_and_h_against_autodiff(output):
    """J = d psi/d theta against AutoDiffXd of psi written from its
    definition (psi_value); h = theta_dot' Hess(psi) theta_dot against the
    derivative along theta_dot of the AutoDiffXd Jacobian (a central
    difference of exact Jacobians: pydrake's AutoDiffXd is first order)."""
    rng = np.random.default_rng(1)
    transform = Transform(REGIONS, output)
    for theta in _points(1):
        theta_dot = rng.uniform(-2, 2, 2)
        x, _, J, h = transform.values(theta, theta_dot)
        np.testing.assert_allclose(
            x,
            [v.value() for v in psi_value(REGIONS, InitializeAutoDiff(theta).ravel(), output)],
            rtol=1e-12,
            atol=1e-12,
        )
        np.testing.assert_allclose(J, _autodiff_jacobian(output, theta), rtol=1e-10, atol=1e-10)
        e = 1e-5
        dJ = (
            _autodiff_jacobian(output, theta + e * theta_dot)
            - _autodiff_jacobian(output, theta - e * theta_dot)
        ) / (2 * e)
        np.testing.assert_allclose(h, dJ @ theta_dot, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("output", ["polar", "identity"])
def test_j_and_h_of_the_composition_against_differences(output):
    rng = np.random.default_rng(1)
    for theta in _points(3):
        theta_dot = rng.uniform(-2, 2, 2)

        def x_of(q, v=theta_dot):
            return composed_terms(REGIONS, q, v, output)[0]

        x, J, h = composed_terms(REGIONS, theta, theta_dot, output)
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
    for theta in _points(2):
        x = composed_terms(REGIONS, theta, np.zeros(2), output)[0]
        np.testing.assert_allclose(composed_inverse(REGIONS, x, output), theta, atol=1e-9)


@pytest.mark.parametrize("output", ["polar", "identity"])
def test_the_inverse_rate_is_the_derivative_of_the_inverse(output):
    rng = np.random.default_rng(4)
    transform = Transform(REGIONS, output)
    for theta in _points(4):
        x = transform.values(theta, np.zeros(2))[0]
        x_rate = rng.uniform(-1, 1, 2)
        t = transform.inverse_terms(*x.tolist(), *x_rate.tolist())
        e = 1e-6
        fd = (transform.inverse(x + e * x_rate) - transform.inverse(x - e * x_rate)) / (2 * e)
        np.testing.assert_allclose(t[:2], theta, atol=1e-9)
        np.testing.assert_allclose(t[2:], fd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("output", ["polar", "identity"])
def test_eta_works_for_any_psi(output):
    """eta needs only psi^-1 and its rate: its s is max |d theta_d / d tau| /
    V_max with theta_d = psi^-1(x_r) of the composed psi, and its theta_d
    output is that psi^-1, inside each region's S2 and outside both."""
    transform = Transform(REGIONS, output)
    dut = FeedforwardTimeScaling(transform, vmax=0.5)
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(5)
    for theta in _points(5):
        x_r = transform.output_terms(*theta.tolist(), 0.0, 0.0)[:2]
        x_r_rate = rng.uniform(-1, 1, 2)
        dut.GetInputPort("reference").FixValue(context, [*x_r, *x_r_rate])
        e = 1e-6
        rate = (
            transform.inverse(np.add(x_r, e * x_r_rate))
            - transform.inverse(np.subtract(x_r, e * x_r_rate))
        ) / (2 * e)
        s = dut.GetOutputPort("s").Eval(context)[0]
        assert s == pytest.approx(max(1.0, np.abs(rate).max() / 0.5), rel=1e-5)
        assert feedforward_scale(transform, x_r, x_r_rate, 0.5)[0] == s
        theta_d = dut.GetOutputPort("theta_d").Eval(context)
        np.testing.assert_allclose(theta_d, transform.inverse(x_r), atol=1e-12)
        # theta_d = D^-1(theta): the reference pushed out of every S1.
        squeeze = Transform(REGIONS, "identity")
        np.testing.assert_allclose(squeeze.values(theta_d, np.zeros(2))[0], theta, atol=1e-9)


@pytest.mark.parametrize("output", ["polar", "identity"])
def test_the_reference_acceleration_is_the_second_derivative_of_x_ref(output):
    """x_ref'' = d/dt (x_r'(tau) / s(tau)) with dtau/dt = 1 / s, against a
    central difference in tau along a straight reference through both S2,
    where eta slows the clock or holds it (ds/dtau >= 0); where it releases
    it, the geometric part x_r'' / s^2 only (scaling.reference_acceleration)."""
    from swerve.systems.reference import PiecewiseLinearPath, reference_terms
    from swerve.systems.scaling import feedforward_scale_flat, reference_acceleration

    transform = Transform(REGIONS, output)
    path = PiecewiseLinearPath((0.0, 4.0), ((-3.3, 2.9), (3.1, -0.2)))
    vmax, e = 0.8, 1e-5

    def scale(tau):
        return feedforward_scale_flat(transform, *reference_terms(transform, path, tau), vmax)

    def rate(tau):
        return np.array(reference_terms(transform, path, tau)[2:]) / scale(tau)

    checked = {"slowing": 0, "releasing": 0}
    for tau in np.linspace(0.1, 3.9, 77):
        r = reference_terms(transform, path, tau)
        s = scale(tau)
        if abs(scale(tau + 1e-3) - 2 * s + scale(tau - 1e-3)) > 1e-4:
            continue  # at a kink of s (max), the two one-sided slopes differ
        a = reference_acceleration(transform, r, vmax)
        if scale(tau + e) >= scale(tau - e):
            fd = (rate(tau + e) - rate(tau - e)) / (2 * e) / s
            np.testing.assert_allclose(a, fd, rtol=1e-4, atol=1e-4)
            checked["slowing"] += 1
        else:
            geometric = np.array(transform.output_acceleration(*r)) / s**2
            np.testing.assert_allclose(a, geometric, rtol=1e-6, atol=1e-9)
            checked["releasing"] += 1
    assert checked["slowing"] > 20 and checked["releasing"] > 5, checked
