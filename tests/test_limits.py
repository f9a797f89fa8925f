"""Where the method stops working: each case of `swerve limits` (full variant),
asserting what it observes, and that a failure is reported in the summary."""

import json

import pytest
from test_cli import swerve

from swerve.diagrams.summary import Summary


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    # The failing cases keep their traces in results/failed of the current folder.
    done = swerve("limits", "--json", cwd=tmp_path_factory.mktemp("limits"))
    assert done.returncode == 0, done.stderr
    return {
        row["case"]: row | {"summary": Summary(**row["summary"])} for row in json.loads(done.stdout)
    }


def holds(row, vmax):
    s = row["summary"]
    assert row["verdict"] == "holds", row["verdict"]
    assert not s.collided and s.min_clearance_m > 0
    assert max(s.max_joint_rate) <= vmax and s.rate_violation == 0
    assert s.settle_time_s <= 4.5


def test_the_paper_holds(rows):
    holds(rows["the paper's experiment"], 5.0)


def test_overestimated_inertia_collides_and_is_reported(rows):
    s = rows["controller's rho +20 %"]["summary"]
    # Too much torque near the obstacle: the arm overshoots into S1, where
    # the time scales blow up and hold it, inside the obstacle.
    assert s.collided is True and s.min_clearance_m < 0
    assert s.entered_s1 is True and s.settle_time_s is None
    assert "collision" in rows["controller's rho +20 %"]["verdict"]


def test_underestimated_inertia_exceeds_vmax_and_is_reported(rows):
    row = rows["controller's rho -20 %"]
    s = row["summary"]
    assert s.collided is False
    assert s.rate_violation > 0.1 and "rate above V_max" in row["verdict"]


@pytest.mark.parametrize("case", ["torque saturation 60 N m", "torque saturation 25 N m"])
def test_torque_saturation_breaks_the_linearization(rows, case):
    row = rows[case]
    s = row["summary"]
    assert max(s.peak_torque_nm) <= float(case.split()[2]) + 1e-9
    assert s.collided is True and s.rate_violation > 0
    assert "collision" in row["verdict"] and "rate above V_max" in row["verdict"]


def test_sensor_noise_is_tolerated(rows):
    holds(rows["noise 1e-3 rad, 1e-2 rad/s"], 5.0)


@pytest.mark.parametrize("case", ["digital controller 1 ms", "digital controller 5 ms"])
def test_a_digital_controller_holds(rows, case):
    holds(rows[case], 5.0)
    assert rows[case]["summary"].control_period_s in (1e-3, 5e-3)


def test_a_second_reference_grazes_the_tip_the_hand_fit_leaves_out(rows):
    # Reference B starts inside the hand region's S2 for k = 2, so k is lowered
    # (to 1.50) to start outside it; it then passes the ellipse's lower tip,
    # where the hand fit leaves part of the obstacle outside S1.
    row = rows["reference B (diagonal, lower side)"]
    s = row["summary"]
    assert s.reference_min_clearance_m < 0  # it does cross the obstacle
    assert -0.005 < s.min_clearance_m < 0.0 and "collision" in row["verdict"]
    assert s.rate_violation == 0.0


@pytest.mark.parametrize("case, vmax", [("V_max = 4 rad/s", 4.0), ("V_max = 6 rad/s", 6.0)])
def test_other_vmax_hold(rows, case, vmax):
    holds(rows[case], vmax)
    assert rows[case]["summary"].vmax == vmax


@pytest.mark.parametrize("case", ["controller's rho +20 %", "controller's rho -20 %"])
def test_governed_holds_under_model_error_where_full_does_not(case):
    from swerve.analysis.limits import CASES, run_case

    (this,) = [c for c in CASES if c.name == case]
    row = run_case(this, variant="governed")
    s = row["summary"]
    assert s.variant == "governed" and row["verdict"] == "holds"
    assert not s.collided and s.rate_violation == 0.0
