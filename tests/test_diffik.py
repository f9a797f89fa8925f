"""The diffik baseline: Drake's DifferentialInverseKinematicsSystem in Swerve's
harness, on the paper's experiment: its command keeps Drake's safety distance
and the joint-velocity limit; the arm tracking that command goes around the
obstacle to the goal but, lagging its command, grazes it."""

import numpy as np
import pytest

from swerve.diagrams import PAPER, make_swerve_diagram, simulate
from swerve.diagrams.swerve_diagram import clearance_along
from swerve.systems.baselines import D_SAFE


@pytest.fixture(scope="module")
def run():
    return simulate(PAPER, variant="diffik", time_controller=True)


def test_the_command_keeps_drakes_safety_distance_around_the_obstacle(run):
    swerve = make_swerve_diagram(PAPER, variant="diffik", log_period=None)
    command = run.traces["diffik_reference"]
    n = command.shape[1] // 2
    clearance = clearance_along(swerve, command[:, :n])
    # Drake's collision constraint is linear in one period: d_safe to 1e-4 m.
    assert clearance.min() >= D_SAFE - 1e-4
    assert run.summary.reference_min_clearance_m < -0.1  # theta_r itself collides


def test_the_arm_goes_around_to_the_goal_and_grazes_the_obstacle(run):
    s = run.summary
    assert s.final_error_rad < 1e-6 and s.settle_time_s < 4.5  # around, not stopped
    # Computed torque lags the command it tracks: the arm passes a few mm into
    # the obstacle where the command keeps d_safe (docs/baselines.md).
    assert s.collided and -0.02 < s.min_clearance_m < 0.0
    assert s.rate_violation == 0.0


@pytest.mark.parametrize("vmax", [5.0, 2.0])
def test_the_commanded_velocity_is_bounded_by_vmax(vmax, run):
    result = (
        run if vmax == 5.0 else simulate(PAPER.replace(**{"control.vmax": vmax}), variant="diffik")
    )
    command = result.traces["diffik_reference"]
    n = command.shape[1] // 2
    peak = np.abs(command[:, n:]).max()
    assert peak <= vmax * (1 + 1e-4)  # to the QP solver's (OSQP's) tolerance
    if vmax == 2.0:
        assert peak == pytest.approx(vmax, rel=1e-3)  # the limit binds


def test_the_controller_time_is_reported(run):
    s = run.summary
    assert 0 < s.controller_time_median_us <= s.controller_time_p99_us
    assert simulate(PAPER, variant="diffik", duration=0.1).summary.controller_time_median_us is None
