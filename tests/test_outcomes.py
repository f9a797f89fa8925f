"""The paper's outcomes (docs/reading.md, section 7), each asserted on a real closed-loop run."""

import numpy as np
import pytest

from swerve.diagrams.scenario import PAPER
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram

VMAX = PAPER.control.vmax


@pytest.fixture(scope="module")
def runs(paper_runs):
    return paper_runs


def test_runs_cover_the_experiment(runs):
    for variant, run in runs.items():
        assert run.summary.variant == variant
        assert run.traces["t"][-1] == pytest.approx(6.0)
        # Logged at every integrator step: hundreds of samples, denser where
        # the motion is fast.
        assert len(run.traces["t"]) > 300
        assert np.all(np.diff(run.traces["t"]) > 0)


def test_1_the_reference_followed_exactly_would_collide(runs):
    for run in runs.values():
        assert run.summary.reference_min_clearance_m < -0.1
        assert np.any(run.traces["reference_clearance"] < 0)


def test_2_with_avoidance_the_arm_never_collides(runs):
    for variant, run in runs.items():
        assert np.all(run.traces["clearance"] > 0), variant
        assert run.summary.min_clearance_m > 0
        assert run.summary.collided is False


def test_the_avoidance_trajectory_is_collision_free(runs):
    """psi^-1(x_r), the reference pushed out of S1, clears the obstacle itself."""
    swerve = make_swerve_diagram()
    theta_d = runs["full"].traces["theta_d"][::10]
    assert np.all(clearance_along(swerve, theta_d) > 0)


def test_3_without_time_scaling_the_rate_exceeds_vmax(runs):
    summary = runs["none"].summary
    assert max(summary.max_joint_rate) > VMAX
    assert summary.rate_violation > 0
    assert summary.time_above_vmax_s > 0


def test_4_with_both_time_scalings_every_rate_stays_within_vmax(runs):
    run = runs["full"]
    assert np.all(np.abs(run.traces["theta_dot"]) <= VMAX)
    assert run.summary.rate_violation == 0.0
    assert run.summary.time_above_vmax_s == 0.0
    # The feedback time scales are what did it: they rose well above 1.
    assert max(run.summary.max_s_feedback) > 2


def test_feedforward_alone_caps_the_reference_but_not_the_arm(runs):
    """A finding: eta keeps the deformed reference at V_max, but the arm's
    tracking transient overshoots it; only the feedback time scales hold."""
    run = runs["feedforward"]
    t, theta_d = run.traces["t"], run.traces["theta_d"]
    reference_rate = np.abs(np.diff(theta_d, axis=0) / np.diff(t)[:, None])
    assert reference_rate.max() <= VMAX * 1.01
    assert run.summary.max_s > 1
    assert max(run.summary.max_joint_rate) > VMAX


def test_5_reaches_the_destination_without_delay(runs):
    summary = runs["full"].summary
    assert summary.final_reference_rad == pytest.approx([3.14, 0.4])
    assert summary.settle_time_s is not None
    assert summary.settle_time_s <= 4.5
    assert summary.final_error_rad < 0.01


def test_the_arm_follows_the_avoidance_trajectory(runs):
    for variant, run in runs.items():
        error = np.max(np.abs(run.traces["theta"] - run.traces["theta_d"]), axis=1)
        # Close at the end in every variant; closely all along without the
        # feedback time scales, which slow the arm down (a lag, not a miss).
        assert error[-1] < 1e-3, variant
        if variant != "full":
            assert error.max() < 0.1, variant


def test_a_digital_controller_at_1_ms_keeps_the_outcomes(runs):
    """The controller sampled every millisecond with a zero-order hold, as on the rig."""
    from swerve.diagrams.run import simulate

    run = simulate(PAPER.replace(**{"control.period": 1e-3}), variant="full")
    assert run.summary.collided is False
    assert max(run.summary.max_joint_rate) <= VMAX
    assert run.summary.settle_time_s <= 4.5
    # It is a different run from the continuous one (the hold delays the
    # torque by up to a period), not the same run relabelled.
    continuous = runs["full"].summary.max_joint_rate
    assert run.summary.max_joint_rate != pytest.approx(continuous, abs=1e-3)


def test_the_digital_diagram_holds_the_torque():
    from pydrake.systems.primitives import ZeroOrderHold

    swerve = make_swerve_diagram(PAPER.replace(**{"control.period": 1e-3}))
    hold = swerve.diagram.GetSubsystemByName("zero_order_hold")
    assert isinstance(hold, ZeroOrderHold)
    assert hold.period() == 1e-3
    eta = swerve.blocks["eta"]
    assert eta.num_continuous_states() == 0 and eta.num_discrete_state_groups() == 1
