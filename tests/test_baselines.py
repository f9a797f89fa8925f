"""The baselines in the same harness as the paper's variants, on the paper's
experiment: tracking follows the reference into
the obstacle; the potential field and the CBF-QP filter do not collide."""

import numpy as np
import pytest

from swerve.diagrams import PAPER, simulate
from swerve.diagrams.swerve_diagram import make_swerve_diagram
from swerve.systems.baselines import (
    BaselineController,
    barrier_rates,
    khatib_acceleration,
    potential_gain,
)


@pytest.fixture(scope="module")
def runs():
    return {m: simulate(variant=m).summary for m in ("tracking", "potential_field", "cbf_qp")}


def test_tracking_follows_the_reference_into_the_obstacle(runs):
    s = runs["tracking"]
    assert s.collided and s.min_clearance_m == pytest.approx(-0.139, abs=2e-3)
    assert s.final_error_rad < 1e-6  # it tracks the reference, obstacle or not


@pytest.mark.parametrize("method", ["potential_field", "cbf_qp"])
def test_the_avoiding_baselines_do_not_collide(runs, method):
    s = runs[method]
    assert not s.collided and s.min_clearance_m > 0.004, s
    assert max(s.max_joint_rate) <= PAPER.control.vmax  # peak rates: see the closing note
    assert s.failure is None


def test_the_cbf_filter_counts_its_programs(runs):
    # One program per evaluation of the controller: every derivative
    # evaluation's and every logged step's (1317 for 1023 derivative
    # evaluations and 293 steps, measured). None is infeasible here: the
    # relaxations counted before were Clarabel stalling on a barrier row of
    # zeros (test_a_barrier_the_acceleration_does_not_enter_is_no_row).
    cbf = runs["cbf_qp"]
    assert cbf.cbf_qp_evaluations == cbf.derivative_evaluations + cbf.steps + 1
    assert cbf.cbf_qp_relaxed_evaluations == cbf.cbf_qp_failed_evaluations == 0
    assert 0 < cbf.cbf_qp_nominal_evaluations < cbf.cbf_qp_evaluations
    assert cbf.cbf_relaxed_share == 0.0


def test_a_barrier_the_acceleration_does_not_enter_is_no_row():
    """A rate barrier of a joint (almost) at rest, or the distance barrier with
    the witness point on joint 1's axis, has a row of (nearly) zeros: it holds
    or fails whatever a is. Given to Clarabel beside the other rows, such a
    row made it stall ("InsufficientProgress") on feasible programs, counted
    as infeasible, and where the relaxed program stalled too, the filter
    passed the nominal command unfiltered. Here joint 1 moves at 1e-9 rad/s
    and the distance barrier asks a1 >= 21: without the check, Clarabel
    reports this feasible program as failed."""
    controller = make_swerve_diagram(PAPER, variant="cbf_qp").blocks["controller"]
    a, slack = controller._solve(
        -0.1, np.array([1.0, 0.0]), 0.0, np.array([1e-9, 1.0]), np.zeros(2), relaxed=False
    )
    np.testing.assert_allclose(a, [21.0, 0.0], atol=1e-6)  # -alpha1 alpha2 (d - D_SAFE)
    assert slack == 0.0
    # Every barrier holds at the nominal command: it is the optimum, no solver call.
    a_nom, rest = np.array([3.0, -1.0]), np.zeros(2)
    before = controller.qp_counts["nominal"]
    a, _ = controller._solve(0.4, np.zeros(2), 0.0, rest, a_nom, relaxed=False)
    np.testing.assert_array_equal(a, a_nom)
    assert controller.qp_counts["nominal"] == before + 1
    # A zero row that fails (h < 0, nothing to act on): infeasible, then relaxed.
    assert controller._solve(-0.1, np.zeros(2), 0.0, rest, a_nom, relaxed=False)[0] is None
    a, slack = controller._solve(-0.1, np.zeros(2), 0.0, rest, a_nom, relaxed=True)
    np.testing.assert_allclose(a, a_nom, atol=1e-6)
    assert slack == pytest.approx(21.0, rel=1e-6)


def test_the_harness_is_the_same():
    """Same plant, clearance monitor and loggers; the controller chain is one block."""
    full = make_swerve_diagram(PAPER, variant="full")
    cbf = make_swerve_diagram(PAPER, variant="cbf_qp")
    assert isinstance(cbf.blocks["controller"], BaselineController)
    # A baseline builds only what it uses: no eta, psi, feedback scaling or PD;
    # the harness's own signals are logged alike.
    assert not {"eta", "psi", "feedback_time_scaling", "pd", "linearizing_torque"} & set(cbf.blocks)
    assert {"state", "torque", "clearance", "theta_r"} <= set(full.loggers) & set(cbf.loggers)
    assert cbf.plant.num_positions() == full.plant.num_positions()


def test_parameter_rules():
    kp, kd = 200.0, 30.0
    a1, a2 = barrier_rates(kp, kd)
    assert a1 + a2 == pytest.approx(kd) and a1 * a2 == pytest.approx(kp)
    eta, d0 = potential_gain(kp), 0.1
    d = d0 / 2
    assert eta * (1 / d - 1 / d0) / d**2 == pytest.approx(kp)


def test_khatib_velocity_limiting():
    # Far from the reference: the command is the velocity V_max along the PD's direction.
    a = khatib_acceleration([0.0, 0.0], [200.0 * 3.0, 0.0], [0.0, 0.0], 30.0, 2.0)
    np.testing.assert_allclose(a, [30.0 * 2.0, 0.0])
    # Close to it: the PD itself.
    a = khatib_acceleration([0.1, 0.0], [3.0, 1.0], [0.0, 0.0], 30.0, 2.0)
    np.testing.assert_allclose(a, [3.0, 1.0])


def test_the_cbf_filter_survives_a_distance_without_a_normal():
    """Touching shapes can give SceneGraph's distance a NaN normal; Drake's
    constraints abort on NaN bounds (found on the 200-problem bench, where it
    killed the workers). The filter then drops the distance barrier for that
    evaluation instead."""
    from types import SimpleNamespace

    controller = make_swerve_diagram(PAPER, variant="cbf_qp").blocks["controller"]

    class Touching:
        def ComputeSignedDistancePairClosestPoints(self, a, b):
            return SimpleNamespace(distance=0.0, p_ACa=np.zeros(3), nhat_BA_W=np.full(3, np.nan))

    plant_context = controller._plant.CreateDefaultContext()
    a, slack = controller._filter(
        Touching(), plant_context, np.array([0.5, -0.2]), np.array([3.0, 1.0])
    )
    assert np.all(np.isfinite(a)) and slack == 0.0


def test_the_cbf_filter_relaxes_and_counts_an_infeasible_program():
    """Joint 1 at V_max, deep in the obstacle (d = -1 m, the distance growing
    along joint 1): its rate barrier forbids speeding up (a1 <= 0), while the
    distance barrier asks for a1 >= 51 rad/s^2: infeasible, so relaxed."""
    from types import SimpleNamespace

    controller = make_swerve_diagram(PAPER, variant="cbf_qp").blocks["controller"]
    controller.nearest = lambda query, plant_context, theta_dot: (-1.0, np.array([1.0, 0.0]), 0.0)
    before = dict(controller.qp_counts)
    a, slack = controller._filter(
        SimpleNamespace(), None, np.array([PAPER.control.vmax, 0.0]), np.array([0.0, 0.0])
    )
    assert slack > 0.0 and a[0] <= 1e-6
    assert controller.qp_counts["solved"] == before["solved"] + 1
    assert controller.qp_counts["relaxed"] == before["relaxed"] + 1


def test_a_method_that_raises_is_a_failed_row_not_a_lost_bench(monkeypatch):
    from swerve.analysis import bench
    from swerve.diagrams.scenario_file import read_toml

    def broken(*args, **kwargs):
        raise RuntimeError("a defect")

    monkeypatch.setattr("swerve.diagrams.run.simulate", broken)
    data = read_toml(__import__("pathlib").Path(__file__).parents[1] / "scenarios" / "paper.toml")
    row = bench.run_task(0, data, "cbf_qp")
    assert row["failure"] == "RuntimeError: a defect" and row["success"] is False
    assert set(row) == set(bench.COLUMNS)


@pytest.mark.parametrize(("problem", "collided_by_m"), [("077", 0.0019), ("102", 0.0105)])
def test_the_cbf_filter_keeps_clear_where_the_fixed_point_model_collided(problem, collided_by_m):
    """Two problems of `swerve bench --problems 200` (seed 0) where the filter
    collided (by ``collided_by_m``, problem 77 with every program feasible)
    while its d'' was that of the point fixed on the link."""
    from pathlib import Path

    from swerve.diagrams.scenario_file import load_scenario

    path = Path(__file__).parent / "data" / f"bench_problem_{problem}.toml"
    s = simulate(load_scenario(path).replace(**{"control.variant": "cbf_qp"})).summary
    assert not s.collided and s.min_clearance_m > 0.004, s
    assert s.failure is None
