"""Each Figure 2 LeafSystem: its ports, and its outputs for fixed inputs."""

import math

import numpy as np
import pytest

from swerve.diagrams.swerve_diagram import make_controller_plant
from swerve.systems import region as R
from swerve.systems.control import LinearizingTorque, PdController
from swerve.systems.ellipsoid import PAPER_REGION
from swerve.systems.reference import PiecewiseLinearPath, ReferenceGenerator
from swerve.systems.scaling import reference_acceleration
from swerve.systems.time_scaling import FeedbackTimeScaling, FeedforwardTimeScaling
from swerve.systems.transform import CoordinateTransform

from closed_form import bias, feedback_scales_independent, mass_matrix

REGION = PAPER_REGION


def ports(system):
    inputs = {
        system.get_input_port(i).get_name(): system.get_input_port(i).size()
        for i in range(system.num_input_ports())
    }
    outputs = {
        system.get_output_port(i).get_name(): system.get_output_port(i).size()
        for i in range(system.num_output_ports())
    }
    return inputs, outputs


def fix(dut, context, **values):
    for name, value in values.items():
        dut.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))


def out(dut, context, name):
    return dut.GetOutputPort(name).Eval(context)


def test_reference_generator():
    dut = ReferenceGenerator(REGION)
    assert ports(dut) == ({"tau": 1}, {"reference": 4, "theta_r": 2, "theta_r_state": 4})
    context = dut.CreateDefaultContext()
    # (38) at tau = 2.5: theta_r = (3.14 * 1.5 / 3, 0.4), moving at (3.14 / 3, 0).
    fix(dut, context, tau=[2.5])
    theta_r = np.array([3.14 * 1.5 / 3, 0.4])
    np.testing.assert_allclose(out(dut, context, "theta_r"), theta_r)
    np.testing.assert_allclose(out(dut, context, "theta_r_state"), [*theta_r, 3.14 / 3, 0.0])
    d = theta_r - np.array([math.pi / 2, 0.0])
    reference = out(dut, context, "reference")
    np.testing.assert_allclose(reference[:2], [math.atan2(d[1], d[0]), math.hypot(*d)])
    # dphi/dt = (d1 * dtheta2 - d2 * dtheta1) / r^2, dr/dt = (d . dtheta) / r.
    w = np.array([3.14 / 3, 0.0])
    r2 = d @ d
    np.testing.assert_allclose(
        reference[2:], [(d[0] * w[1] - d[1] * w[0]) / r2, d @ w / math.sqrt(r2)]
    )
    # Before the first and after the last waypoint the reference holds.
    fix(dut, context, tau=[7.0])
    np.testing.assert_allclose(out(dut, context, "theta_r"), [3.14, 0.4])
    np.testing.assert_array_equal(out(dut, context, "reference")[2:], [0, 0])
    fix(dut, context, tau=[0.5])
    np.testing.assert_allclose(out(dut, context, "theta_r"), [0.0, 0.25])


def test_piecewise_linear_path_rejects_bad_waypoints():
    with pytest.raises(ValueError, match="strictly increasing"):
        PiecewiseLinearPath([0, 1, 1], [[0, 0], [1, 1], [2, 2]])
    with pytest.raises(ValueError, match="one .* waypoint per time"):
        PiecewiseLinearPath([0, 1], [[0, 0]])


@pytest.mark.parametrize("enabled", [True, False])
def test_feedforward_time_scaling(enabled):
    dut = FeedforwardTimeScaling(REGION, vmax=1.0, enabled=enabled)
    assert ports(dut) == (
        {"reference": 4},
        {"tau": 1, "desired_state": 4, "s": 1, "theta_d": 2, "desired_acceleration": 2},
    )
    assert dut.num_continuous_states() == 1
    context = dut.CreateDefaultContext()
    assert context.get_continuous_state_vector()[0] == 0.0
    x_r, x_r_rate = np.array([1.0, 0.3]), np.array([2.0, 0.5])
    fix(dut, context, reference=np.concatenate((x_r, x_r_rate)))
    # Independently: theta_d(tau) = psi^-1(x_r(tau)), its tau-rate by central differences.
    e = 1e-6
    theta_rate = (
        R.psi_inverse(REGION, x_r + e * x_r_rate) - R.psi_inverse(REGION, x_r - e * x_r_rate)
    ) / (2 * e)
    s_expected = max(1.0, np.max(np.abs(theta_rate)) / 1.0) if enabled else 1.0
    assert s_expected > 1 or not enabled
    s = out(dut, context, "s")[0]
    assert s == pytest.approx(s_expected, rel=1e-7)
    desired = out(dut, context, "desired_state")
    np.testing.assert_allclose(desired[:2], x_r)
    np.testing.assert_allclose(desired[2:], x_r_rate / s_expected, rtol=1e-7)
    np.testing.assert_allclose(out(dut, context, "theta_d"), R.psi_inverse(REGION, x_r))
    np.testing.assert_allclose(
        out(dut, context, "desired_acceleration"),
        reference_acceleration(REGION, [*x_r, *x_r_rate], 1.0, enabled),
    )
    derivatives = dut.EvalTimeDerivatives(context).CopyToVector()
    assert derivatives[0] == pytest.approx(1.0 / s_expected, rel=1e-7)
    context.SetContinuousState([1.25])
    assert out(dut, context, "tau")[0] == 1.25


def test_feedforward_time_scaling_as_a_digital_clock():
    dut = FeedforwardTimeScaling(REGION, vmax=1.0, period=0.01)
    assert dut.num_continuous_states() == 0
    assert dut.num_discrete_state_groups() == 1
    context = dut.CreateDefaultContext()
    x_r, x_r_rate = np.array([1.0, 0.3]), np.array([2.0, 0.5])
    fix(dut, context, reference=np.concatenate((x_r, x_r_rate)))
    s = out(dut, context, "s")[0]
    assert s > 1
    context.SetDiscreteState([0.5])
    updated = dut.EvalUniquePeriodicDiscreteUpdate(context).value()
    assert updated[0] == pytest.approx(0.5 + 0.01 / s)
    assert out(dut, context, "tau")[0] == 0.5


def test_feedforward_rejects_bad_vmax():
    with pytest.raises(ValueError, match="vmax must be a finite number > 0"):
        FeedforwardTimeScaling(REGION, vmax=0.0)


def test_coordinate_transform():
    dut = CoordinateTransform(REGION)
    assert ports(dut) == ({"state": 4}, {"x_state": 4, "linearization": 6})
    context = dut.CreateDefaultContext()
    # A pose in S2 but not in S1: 1.5 mu(phi) from theta0.
    phi = 2.5
    theta = np.array(REGION.theta0) + 1.5 * R.mu(REGION, phi) * np.array(
        [math.cos(phi), math.sin(phi)]
    )
    theta_dot = np.array([1.5, -0.8])
    fix(dut, context, state=np.concatenate((theta, theta_dot)))
    e = 1e-6
    psi = lambda th: R.psi(REGION, th)  # noqa: E731
    J_fd = np.column_stack([(psi(theta + e * c) - psi(theta - e * c)) / (2 * e) for c in np.eye(2)])
    np.testing.assert_allclose(out(dut, context, "x_state")[:2], psi(theta))
    linearization = out(dut, context, "linearization")
    np.testing.assert_allclose(linearization[:4], J_fd.ravel(), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(out(dut, context, "x_state")[2:], J_fd @ theta_dot, rtol=1e-7)
    # h = (d^2/de^2) psi(theta + e theta_dot) at e = 0.
    h_fd = (psi(theta + 1e-4 * theta_dot) - 2 * psi(theta) + psi(theta - 1e-4 * theta_dot)) / 1e-8
    np.testing.assert_allclose(linearization[4:], h_fd, rtol=1e-5)


@pytest.mark.parametrize("enabled", [True, False])
def test_feedback_time_scaling(enabled):
    dut = FeedbackTimeScaling(REGION, (10.0, 5.0), enabled=enabled)
    assert ports(dut) == ({"x_state": 4}, {"s_feedback": 2, "feedback_terms": 6})
    context = dut.CreateDefaultContext()
    x, x_rate = np.array([2.0, 0.4]), np.array([-1.6, 0.7])
    fix(dut, context, x_state=np.concatenate((x, x_rate)))
    s = out(dut, context, "s_feedback")
    terms = out(dut, context, "feedback_terms")
    a, B_full = terms[:2], terms[2:].reshape(2, 2)
    assert B_full[0, 1] == 0.0 and B_full[1, 0] == 0.0  # the paper's B is diagonal
    B = np.diag(B_full)
    if not enabled:
        np.testing.assert_array_equal(s, [1, 1])
        np.testing.assert_array_equal(a, [0, 0])
        np.testing.assert_array_equal(B, [1, 1])
        return
    # (28)-(32) by hand; |phi_dot| = 1.6 > 1 (beta1 = 10), |nu_dot| = 0.7 <= 1 (beta2 = 0).
    s1, s2 = feedback_scales_independent(REGION, x, x_rate, (10.0, 5.0))
    np.testing.assert_allclose(s, [s1, s2], rtol=1e-4)
    np.testing.assert_allclose(B, [s1**2 + 2 * s1 * 10 * 0.6 * 1.6, s2**2], rtol=1e-4)
    # a_i = s_i (d s_i/dt at fixed x_dot) x_dot_i, by a difference along x_rate.
    e = 1e-6
    fix(dut, context, x_state=np.concatenate((x + e * x_rate, x_rate)))
    s_plus = out(dut, context, "s_feedback").copy()
    fix(dut, context, x_state=np.concatenate((x - e * x_rate, x_rate)))
    s_minus = out(dut, context, "s_feedback").copy()
    np.testing.assert_allclose(a, s * (s_plus - s_minus) / (2 * e) * x_rate, rtol=1e-5)


def test_pd_law_alone():
    from swerve.systems.control import pd_law

    v = pd_law([0.5, 1.0, 0.1, 0.2], [0.4, 0.8, 0.0, 0.4], [2.0, 1.0], (200.0, 100.0), (30.0, 20.0))
    assert v == pytest.approx([200 * 0.1 + 30 * 2.0 * 0.1, 100 * 0.2 + 20 * 1.0 * (-0.2)])


def test_pd_controller():
    dut = PdController(wraps=(0,))  # the polar map's phi wraps
    assert ports(dut) == ({"desired_state": 4, "x_state": 4, "s_feedback": 2}, {"v": 2})
    context = dut.CreateDefaultContext()
    # A phi error across the +-pi cut is wrapped: 3.1 - (-3.1) is -0.0832, not 6.2.
    fix(
        dut,
        context,
        desired_state=[3.1, 0.5, 0.2, -0.1],
        x_state=[-3.1, 0.45, 0.0, 0.3],
        s_feedback=[2.0, 1.5],
    )
    e_phi = 3.1 - (-3.1) - 2 * math.pi
    expected = [200 * e_phi + 30 * 2.0 * 0.2, 200 * 0.05 + 30 * 1.5 * (-0.4)]
    np.testing.assert_allclose(out(dut, context, "v"), expected)
    with pytest.raises(ValueError, match="stable error equation"):
        PdController(kp=200, kd=-1)


def test_linearizing_torque_keeps_its_plant_alive():
    import gc

    dut = LinearizingTorque(make_controller_plant())  # the only reference to the plant
    gc.collect()
    context = dut.CreateDefaultContext()
    dut.GetInputPort("estimated_state").FixValue(context, [0.5, 0.4, 1.0, -1.0])
    dut.GetInputPort("v").FixValue(context, [1.0, 2.0])
    dut.GetInputPort("feedback_terms").FixValue(context, [0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    dut.GetInputPort("linearization").FixValue(context, [1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    assert np.all(np.isfinite(dut.GetOutputPort("actuation").Eval(context)))


def test_linearizing_torque_is_27():
    plant = make_controller_plant()
    dut = LinearizingTorque(plant)
    assert ports(dut) == (
        {"estimated_state": 4, "v": 2, "feedback_terms": 6, "linearization": 6},
        {"actuation": 2},
    )
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(11)
    for _ in range(20):
        theta, theta_dot = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
        v, a, h = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        # Diagonal (the paper's) and full (the governed variant's) B.
        B = np.diag(rng.uniform(0.5, 3, 2)) + (_ % 2) * rng.normal(scale=0.3, size=(2, 2))
        J = rng.normal(size=(2, 2)) + 2 * np.eye(2)
        fix(
            dut,
            context,
            estimated_state=np.concatenate((theta, theta_dot)),
            v=v,
            feedback_terms=np.concatenate((a, B.ravel())),
            linearization=np.concatenate((J.ravel(), h)),
        )
        # (27) with the paper's closed-form M and k (docs/reading.md, section 1).
        u_theta = np.linalg.solve(J, -h + np.linalg.solve(B, v - a))
        expected = bias(theta, theta_dot) + mass_matrix(theta) @ u_theta
        np.testing.assert_allclose(out(dut, context, "actuation"), expected, rtol=1e-9, atol=1e-9)
