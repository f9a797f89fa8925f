"""The `governed` variant: the rate-governed time scale alone (against
independent numbers), its LeafSystem, and the rate bound on real closed-loop runs."""

import math

import numpy as np
import pytest

from swerve.analysis.sweep import REVERSE, reference_scenario
from swerve.diagrams import PAPER, make_swerve_diagram, simulate
from swerve.systems import region as R
from swerve.systems.ellipsoid import PAPER_REGION
from swerve.systems.scaling import GOVERNOR_P, GOVERNOR_Q, governed_scale, governed_terms_flat
from swerve.systems.time_scaling import RateGovernedTimeScaling

REGION = PAPER_REGION


def _s(theta_dot, vmax, p=GOVERNOR_P, q=GOVERNOR_Q):
    """s = (1 - sigma^p)^(-q), sigma = ||theta_dot||_p / V_max, by numpy."""
    sigma = np.linalg.norm(theta_dot, ord=p) / vmax
    return (1.0 - sigma**p) ** (-q)


@pytest.mark.parametrize("theta_dot", [(0.3, -0.2), (2.9, 0.1), (-1.0, 2.99), (0.0, 0.0)])
def test_the_scale_and_its_gradient(theta_dot):
    vmax = 3.0
    s, g1, g2, capped = governed_scale(*theta_dot, vmax)
    assert not capped and s >= 1.0
    assert s == pytest.approx(_s(np.array(theta_dot), vmax), rel=1e-12)
    e = 1e-7
    for j, g in enumerate((g1, g2)):
        step = np.zeros(2)
        step[j] = e
        fd = (_s(np.array(theta_dot) + step, vmax) - _s(np.array(theta_dot) - step, vmax)) / (2 * e)
        assert g == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_the_scale_is_capped_at_and_beyond_vmax():
    s_at, _, _, capped_at = governed_scale(3.0, 0.0, 3.0)
    s_far, g1, g2, capped_far = governed_scale(1e300, -1e300, 3.0)
    assert capped_at and capped_far and s_at == s_far and (g1, g2) == (0.0, 0.0)
    assert math.isfinite(s_at) and s_at > 1e6


@pytest.mark.parametrize("q", [GOVERNOR_Q, 1.0 / GOVERNOR_P])
def test_in_the_scaled_time_the_joint_rate_maps_inside_vmax(q):
    # theta' = s theta_dot and rho = ||theta'||_p / V_max = s (1 - s^(-1/q))^(1/p),
    # increasing in s: any finite theta' comes from one s, and a theta_dot inside V_max.
    def brentq(f, lo, hi, xtol):  # bisection: f(lo) < 0 < f(hi)
        while hi - lo > xtol * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
        return 0.5 * (lo + hi)

    vmax, p = 2.0, GOVERNOR_P
    for theta_prime in ([0.1, 0.2], [5.0, -3.0], [12.0, 1.0]):
        theta_prime = np.array(theta_prime)
        rho = np.linalg.norm(theta_prime, ord=p) / vmax
        s = brentq(lambda s, r=rho: s * (1 - s ** (-1 / q)) ** (1 / p) - r, 1.0, 1e6, xtol=1e-14)
        theta_dot = theta_prime / s
        assert np.abs(theta_dot).max() < vmax
        assert governed_scale(*theta_dot, vmax, q=q)[0] == pytest.approx(s, rel=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_a_and_b_are_the_chain_rule(seed):
    """x'' = s d/dt (s x_dot) along a trajectory equals a + B x_ddot."""
    rng = np.random.default_rng(seed)
    vmax = 4.0
    theta = np.array([0.3, 0.9]) + rng.uniform(-0.2, 0.2, 2)  # in S2, outside S1
    theta_dot = rng.uniform(-2.0, 2.0, 2)
    theta_ddot = rng.uniform(-5.0, 5.0, 2)

    def at(t):
        q = theta + theta_dot * t + 0.5 * theta_ddot * t * t
        qd = theta_dot + theta_ddot * t
        x, x_dot, J, h = R.psi_jacobian_and_h(REGION, q, qd)
        return x_dot, J, h, qd

    def x_prime(t):
        x_dot, _, _, qd = at(t)
        return governed_scale(*qd, vmax)[0] * x_dot

    e = 1e-6
    s0 = governed_scale(*theta_dot, vmax)[0]
    x_second = s0 * (x_prime(e) - x_prime(-e)) / (2 * e)
    x_dot, J, h, _ = at(0.0)
    terms = governed_terms_flat(*x_dot, *J.ravel(), *h, vmax)
    a, B = np.array(terms[2:4]), np.array(terms[4:8]).reshape(2, 2)
    x_ddot = J @ theta_ddot + h
    np.testing.assert_allclose(a + B @ x_ddot, x_second, rtol=1e-5, atol=1e-7)
    assert terms[0] == terms[1] == pytest.approx(s0)


def test_the_leaf_system():
    dut = RateGovernedTimeScaling(vmax=3.0)
    inputs = {dut.get_input_port(i).get_name(): dut.get_input_port(i).size() for i in range(2)}
    outputs = {dut.get_output_port(i).get_name(): dut.get_output_port(i).size() for i in range(2)}
    assert inputs == {"x_state": 4, "linearization": 6}
    assert outputs == {"s_feedback": 2, "feedback_terms": 6}
    context = dut.CreateDefaultContext()
    theta, theta_dot = np.array([0.4, 1.0]), np.array([1.5, -2.0])
    x, x_dot, J, h = R.psi_jacobian_and_h(REGION, theta, theta_dot)
    dut.GetInputPort("x_state").FixValue(context, np.concatenate((x, x_dot)))
    dut.GetInputPort("linearization").FixValue(context, np.concatenate((J.ravel(), h)))
    expected = governed_terms_flat(*x_dot, *J.ravel(), *h, 3.0)
    np.testing.assert_allclose(
        dut.GetOutputPort("s_feedback").Eval(context), expected[:2], rtol=1e-12
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("feedback_terms").Eval(context), expected[2:], rtol=1e-12
    )
    # s depends on the joint rate J^-1 x_dot, the arm's own.
    assert expected[0] == pytest.approx(_s(theta_dot, 3.0), rel=1e-9)
    with pytest.raises(ValueError, match="vmax"):
        RateGovernedTimeScaling(vmax=0.0)


@pytest.mark.parametrize("vmax", [1.5, 3.0, 5.0])
@pytest.mark.parametrize("reference", ["paper", "reverse"])
def test_governed_keeps_every_joint_rate_under_vmax(vmax, reference):
    base = PAPER if reference == "paper" else PAPER.replace(**{"reference.waypoints": REVERSE})
    scenario = reference_scenario(base, vmax)
    s = simulate(scenario, variant="governed").summary
    assert max(s.max_joint_rate) <= 1.01 * vmax, s.max_joint_rate
    assert not s.collided and s.min_clearance_m > 0
    assert s.settle_time_s is not None and s.settle_time_s < s.duration_s - 0.5
    assert s.failure is None


def test_full_keeps_the_papers_figures(paper_runs):
    s = paper_runs["full"].summary
    assert s.max_joint_rate == pytest.approx([3.821, 3.582], abs=1e-3)
    assert s.min_clearance_m == pytest.approx(0.008916, abs=2e-6)
    assert s.settle_time_s == pytest.approx(4.233, abs=1e-3)
    assert s.max_s_feedback == pytest.approx([10.82, 3.981], abs=1e-2)


def test_the_minimum_clearance_is_found_between_steps():
    from swerve.diagrams.run_figures import refined_min_clearance

    run = simulate(PAPER.replace(duration=3.0), variant="governed")
    t, c = run.traces["t"], run.traces["clearance"]
    refined = run.summary.min_clearance_m
    assert refined <= c.min()  # between the samples, never above them
    swerve_diagram = make_swerve_diagram(PAPER.replace(duration=3.0), variant="governed")
    assert refined == refined_min_clearance(
        swerve_diagram,
        t,
        run.traces["theta"],
        run.traces["theta_dot"],
        c,
    )
    tight = simulate(
        PAPER.replace(duration=3.0), variant="governed", accuracy=1e-7, max_step=1e-3
    ).summary.min_clearance_m
    assert refined == pytest.approx(tight, abs=2e-5)
