"""psi, its inverse, J and h (docs/reading.md, section 3), and the time-scaling math
(sections 4-5)."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from swerve.systems import region as R
from swerve.systems import scaling as S
from swerve.systems.ellipsoid import PAPER_REGION, solve_a2

from closed_form import feedback_scales_independent

REGION = PAPER_REGION


def random_points(rng, n, lo, hi, region=REGION):
    """theta at radii between lo mu(phi) and hi mu(phi) about theta0."""
    out = []
    for _ in range(n):
        phi = rng.uniform(-math.pi, math.pi)
        r = rng.uniform(lo, hi) * R.mu(region, phi)
        out.append(np.array(region.theta0) + r * np.array([math.cos(phi), math.sin(phi)]))
    return out


def test_a2_is_the_root_for_k():
    assert REGION.a2 == pytest.approx(2.33112, abs=1e-5)
    for k in (1.2, 1.5, 2.0, 3.0, 10.0):
        a2 = solve_a2(k)
        assert math.tan(a2 * (1 - 1 / k)) == pytest.approx(a2, rel=1e-12)
    with pytest.raises(ValueError, match="greater than 1"):
        solve_a2(1.0)


def test_mu_is_the_ellipse_35():
    # On the a-axis mu = a; on the b-axis mu = b.
    assert R.mu(REGION, REGION.phi0) == pytest.approx(1.78)
    assert R.mu(REGION, REGION.phi0 + math.pi / 2) == pytest.approx(0.42)
    # The reading's check point theta = (0.65, 1.50) lies within about 1 % of the boundary.
    phi, r = R.psi0(REGION, (0.65, 1.50))
    assert abs(r / R.mu(REGION, phi) - 1) < 0.011
    # The derivatives of mu against central differences.
    e = 1e-6
    for phi in np.linspace(-3, 3, 13):
        m, m1, m2 = R.mu_derivatives(REGION, phi)
        assert m1 == pytest.approx(
            (R.mu(REGION, phi + e) - R.mu(REGION, phi - e)) / (2 * e), abs=1e-7
        )
        fd2 = (R.mu_derivatives(REGION, phi + e)[1] - R.mu_derivatives(REGION, phi - e)[1]) / (
            2 * e
        )
        assert m2 == pytest.approx(fd2, abs=1e-6)


@pytest.mark.parametrize("phi", np.linspace(-math.pi, math.pi, 17))
def test_nu_meets_13_and_is_c2_at_k_mu(phi):
    m = R.mu(REGION, phi)
    K = REGION.k * m
    nu = lambda r: R.nu_derivatives(REGION, r, phi)  # noqa: E731
    assert nu(m)[0] == pytest.approx(0.0, abs=1e-12)
    rs = np.linspace(m, K, 400)[1:-1]
    values = np.array([nu(r)[0] for r in rs])
    assert np.all(values > 0) and np.all(values < rs)
    assert np.all(np.diff(values) > 0)  # strictly increasing in r
    for r in (K, 1.3 * K):
        assert nu(r)[0] == r
    # C2 at r = k mu: value, first and second derivatives in r and phi match
    # the outside branch nu = r from just inside.
    inside = nu(K * (1 - 1e-10))
    assert inside[0] == pytest.approx(K, abs=1e-8)
    assert inside[1] == pytest.approx(1.0, abs=1e-7)  # nu_r
    assert inside[2] == pytest.approx(0.0, abs=1e-7)  # nu_phi
    assert inside[3] == pytest.approx(0.0, abs=1e-7)  # nu_rr
    assert inside[4] == pytest.approx(0.0, abs=1e-7)  # nu_rphi
    assert inside[5] == pytest.approx(0.0, abs=1e-7)  # nu_phiphi


def test_inverse_round_trips_outside_s1():
    rng = np.random.default_rng(2)
    for theta in random_points(rng, 300, 1.0 + 1e-6, 3.0):
        x = R.psi(REGION, theta)
        np.testing.assert_allclose(R.psi_inverse(REGION, x), theta, atol=1e-12)
    # And nu = 0 maps to the boundary of S1: psi^-1 never enters the obstacle.
    for phi in np.linspace(-3, 3, 7):
        theta = R.psi_inverse(REGION, (phi, 0.0))
        assert R.psi0(REGION, theta)[1] == pytest.approx(R.mu(REGION, phi), rel=1e-12)


def test_psi_is_the_polar_map_outside_s2():
    rng = np.random.default_rng(3)
    for theta in random_points(rng, 100, REGION.k, 4.0):
        np.testing.assert_array_equal(R.psi(REGION, theta), R.psi0(REGION, theta))
        _, _, J, h = R.psi_jacobian_and_h(REGION, theta, rng.normal(size=2))
        np.testing.assert_allclose(J, R.psi0_jacobian(REGION, theta), rtol=1e-14)


def psi_autodiff(theta_ad, region=REGION):
    """psi written again on AutoDiffXd scalars, straight from (8), (9), (35) and nu."""
    d1 = theta_ad[0] - region.theta0[0]
    d2 = theta_ad[1] - region.theta0[1]
    phi = np.arctan2(d2, d1)
    r = np.sqrt(d1 * d1 + d2 * d2)
    a, b, k, a2 = region.a, region.b, region.k, region.a2
    mu = (
        a
        * b
        / np.sqrt(a**2 * np.sin(phi - region.phi0) ** 2 + b**2 * np.cos(phi - region.phi0) ** 2)
    )
    K = k * mu
    if r.value() >= K.value():
        return [phi, r]
    return [phi, K - (K / a2) * np.tan(a2 * (1 - r / K))]


def test_jacobian_matches_autodiff_and_h_matches_finite_differences():
    rng = np.random.default_rng(4)
    worst_J = worst_h = 0.0
    for theta in random_points(rng, 200, 1.01, 2.5):
        theta_dot = rng.normal(size=2) * 3
        x, x_dot, J, h = R.psi_jacobian_and_h(REGION, theta, theta_dot)
        ad = psi_autodiff(InitializeAutoDiff(theta).ravel())
        J_ad = np.vstack([ExtractGradient(np.array([v])) for v in ad])
        np.testing.assert_allclose(x, [v.value() for v in ad], atol=1e-12)
        worst_J = max(worst_J, np.max(np.abs(J - J_ad)) / np.max(np.abs(J_ad)))
        np.testing.assert_allclose(x_dot, J_ad @ theta_dot, rtol=1e-9, atol=1e-12)
        # h = d/de [J(theta + e theta_dot) theta_dot] at e = 0, by AutoDiff in e
        # along the line, then a central difference of the AutoDiff J.
        e = 1e-6
        J_plus = R.psi_jacobian_and_h(REGION, theta + e * theta_dot, theta_dot)[1]
        J_minus = R.psi_jacobian_and_h(REGION, theta - e * theta_dot, theta_dot)[1]
        h_fd = (J_plus - J_minus) / (2 * e)
        worst_h = max(worst_h, np.max(np.abs(h - h_fd)) / max(1.0, np.max(np.abs(h))))
    assert worst_J < 1e-12, worst_J
    assert worst_h < 1e-6, worst_h


def test_inverse_partials_match_finite_differences():
    rng = np.random.default_rng(5)
    e = 1e-6
    keys = [
        ("r", "r_phi", "r_nu"),
        ("r_phi", "r_phi_phi", "r_phi_nu"),
        ("r_nu", "r_nu_phi", "r_nunu"),
        ("r_nunu", "r_nunu_phi", "r_nunu_nu"),
    ]
    for _ in range(100):
        phi = rng.uniform(-math.pi, math.pi)
        nu = rng.uniform(-0.2, 1.1) * REGION.k * R.mu(REGION, phi)
        d = R.r_of_nu_derivatives(REGION, phi, nu)._asdict()
        for f, f_phi, f_nu in keys:
            g = lambda p, n: R.r_of_nu_derivatives(REGION, p, n)._asdict()[f]  # noqa: B023, E731
            assert d[f_phi] == pytest.approx((g(phi + e, nu) - g(phi - e, nu)) / (2 * e), abs=2e-6)
            assert d[f_nu] == pytest.approx((g(phi, nu + e) - g(phi, nu - e)) / (2 * e), abs=2e-6)
        # r_nunu >= 0 everywhere in S2 and 0 outside.
        assert d["r_nunu"] >= 0


def test_inverse_rate_matches_finite_differences():
    rng = np.random.default_rng(6)
    for _ in range(50):
        phi = rng.uniform(-math.pi, math.pi)
        x = np.array([phi, rng.uniform(0, 3) * R.mu(REGION, phi)])
        x_rate = rng.normal(size=2)
        theta, theta_rate = R.psi_inverse_and_rate(REGION, x, x_rate)
        e = 1e-6
        fd = (R.psi_inverse(REGION, x + e * x_rate) - R.psi_inverse(REGION, x - e * x_rate)) / (
            2 * e
        )
        np.testing.assert_allclose(theta_rate, fd, atol=1e-7)
        np.testing.assert_allclose(theta, R.psi_inverse(REGION, x))


def test_wrap_angle():
    assert R.wrap_angle(math.pi) == math.pi
    assert R.wrap_angle(-math.pi) == math.pi
    assert R.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert R.wrap_angle(0.25) == 0.25


def test_feedback_scales_match_28_to_32_and_their_gradient():
    rng = np.random.default_rng(7)
    gamma = (10.0, 5.0)
    e = 1e-6
    for _ in range(100):
        phi = rng.uniform(-math.pi, math.pi)
        nu = rng.uniform(0.02, 1.3) * REGION.k * R.mu(REGION, phi)
        x, x_dot = np.array([phi, nu]), rng.normal(size=2) * 2
        s, ds_dx, beta = S.feedback_scales(REGION, x, x_dot, gamma)
        np.testing.assert_allclose(
            s, feedback_scales_independent(REGION, x, x_dot, gamma), rtol=1e-4
        )
        assert np.all(s > 0)
        fd = np.column_stack(
            [
                (
                    S.feedback_scales(REGION, x + e * ej, x_dot, gamma)[0]
                    - S.feedback_scales(REGION, x - e * ej, x_dot, gamma)[0]
                )
                / (2 * e)
                for ej in np.eye(2)
            ]
        )
        np.testing.assert_allclose(ds_dx, fd, rtol=1e-5, atol=1e-6)


def test_feedback_terms_are_the_chain_rule():
    """d^2 x_i/d tau_i^2 = a_i + B_ii x_ddot_i, checked on a path x(t) by differences."""
    gamma = (10.0, 5.0)
    rng = np.random.default_rng(8)
    for _ in range(30):
        phi0 = rng.uniform(-math.pi, math.pi)
        x0 = np.array([phi0, rng.uniform(0.1, 1.5) * REGION.k * R.mu(REGION, phi0)])
        v0 = rng.normal(size=2) * 2
        acc = rng.normal(size=2)

        # On x(t) = x0 + v0 t + acc t^2 / 2: dx_i/dtau_i = s_i x_dot_i, and
        # d^2 x_i/dtau_i^2 = s_i d/dt (s_i x_dot_i).
        def scaled_rate(t, x0=x0, v0=v0, acc=acc):
            x, x_dot = x0 + v0 * t + 0.5 * acc * t * t, v0 + acc * t
            return S.feedback_scales(REGION, x, x_dot, gamma)[0] * x_dot

        e = 1e-6
        s, a, B = S.feedback_terms(REGION, x0, v0, gamma)
        lhs = s * (scaled_rate(e) - scaled_rate(-e)) / (2 * e)
        np.testing.assert_allclose(a + B * acc, lhs, rtol=1e-5, atol=1e-5)


def test_feedback_outside_s2_is_the_rate_term_only():
    x = np.array([0.25, 2.0])  # nu = 2 > k mu everywhere (k mu <= 3.56)
    s, a, B = S.feedback_terms(REGION, x, np.array([0.5, -0.5]), (10, 5))
    np.testing.assert_array_equal(s, [1, 1])
    np.testing.assert_array_equal(a, [0, 0])
    np.testing.assert_array_equal(B, [1, 1])
    s, a, B = S.feedback_terms(REGION, x, np.array([3.0, -2.0]), (10, 5))
    np.testing.assert_allclose(s, [1 + 10 * 4, 1 + 5 * 1])
    np.testing.assert_allclose(
        B, [s[0] ** 2 + 2 * s[0] * 10 * 2 * 3, s[1] ** 2 + 2 * s[1] * 5 * 1 * 2]
    )


def test_feedforward_scale_is_19():
    x_r = np.array([1.0, 0.3])  # inside S2: the deformed reference is faster
    x_r_rate = np.array([2.0, 0.5])
    s, theta_d, theta_d_rate = S.feedforward_scale(REGION, x_r, x_r_rate, vmax=1.0)
    V = np.max(np.abs(theta_d_rate))
    assert s == pytest.approx(max(1.0, V / 1.0))
    assert s > 1
    s_big, _, _ = S.feedforward_scale(REGION, x_r, x_r_rate, vmax=1e3)
    assert s_big == 1.0


def test_settle_time_and_time_above_interpolate_crossings():
    from swerve.diagrams.run_figures import settle_time, time_above

    t = np.array([0.0, 1.0, 2.0, 3.0])
    theta = np.array([[0.5, 0.0], [0.03, 0.0], [0.0, 0.005], [0.0, 0.0]])
    # err = 0.5, 0.03, 0.005, 0: crosses 0.01 at 1 + (0.03 - 0.01) / 0.025 = 1.8.
    assert settle_time(t, theta, np.zeros(2)) == pytest.approx(1.8)
    assert settle_time(t, theta, np.zeros(2), tolerance=1.0) == 0.0
    assert settle_time(t, theta + [1.0, 0.0], np.zeros(2)) is None
    rates = np.array([[0.0, 4.0], [0.0, 6.0], [6.0, 0.0], [4.0, 0.0]])
    # Above 5 from t = 0.5 to t = 2.5.
    assert time_above(t, rates, 5.0) == pytest.approx(2.0)
    assert time_above(t, rates, 7.0) == 0.0


def test_first_order_inverse_radius_agrees_with_the_full_one():
    rng = np.random.default_rng(9)
    for _ in range(200):
        phi = rng.uniform(-math.pi, math.pi)
        nu = rng.uniform(-0.2, 1.5) * REGION.k * R.mu(REGION, phi)
        phi_rate, nu_rate = rng.normal(size=2)
        d = R.r_of_nu_derivatives(REGION, phi, nu)
        c, s = math.cos(phi), math.sin(phi)
        r_rate = d.r_phi * phi_rate + d.r_nu * nu_rate
        expected = (
            REGION.theta0[0] + d.r * c,
            REGION.theta0[1] + d.r * s,
            r_rate * c - d.r * s * phi_rate,
            r_rate * s + d.r * c * phi_rate,
        )
        got = R.psi_inverse_and_rate_terms(REGION, phi, nu, phi_rate, nu_rate)
        assert got == pytest.approx(expected, rel=1e-14, abs=1e-15)
