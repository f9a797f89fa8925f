"""The SceneGraph clearance, and the ellipse S1 against the exact joint-space obstacle."""

import numpy as np
import pytest

from swerve.analysis.joint_space import measure_joint_space_obstacle
from swerve.diagrams.scenario import PAPER
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram

from closed_form import centre_line_clearance


@pytest.fixture(scope="module")
def swerve():
    return make_swerve_diagram()


def test_clearance_monitor_ports(swerve):
    monitor = swerve.blocks["clearance"]
    assert monitor.num_input_ports() == 1
    assert monitor.get_input_port(0).get_name() == "geometry_query"
    assert monitor.GetOutputPort("clearance").size() == 1


def test_clearance_is_centre_line_distance_minus_030(swerve):
    rng = np.random.default_rng(10)
    thetas = np.vstack(
        [
            rng.uniform(-np.pi, np.pi, (150, 2)),
            [[np.pi / 2, 0.0], [0.0, 0.4], [1.2, 0.4], [np.pi / 2, 0.4], [3.14, 0.4]],
        ]
    )
    measured = clearance_along(swerve, thetas)
    expected = np.array([centre_line_clearance(t) for t in thetas])
    # Both signs occur: separated and penetrating poses.
    assert np.any(expected < -0.05) and np.any(expected > 0.05)
    # Capsule-cylinder distance comes from FCL's GJK/EPA, whose tolerance
    # shows: within 5e-5 m near contact (penetration depths within 1e-6 m),
    # up to about 2 % of the distance far away (measured: 2.7e-5 m and 1.6 %).
    near = np.abs(expected) < 0.1
    assert np.count_nonzero(near) > 10
    np.testing.assert_allclose(measured[near], expected[near], atol=5e-5)
    np.testing.assert_allclose(measured[expected < 0], expected[expected < 0], atol=2e-6)
    np.testing.assert_allclose(measured[~near], expected[~near], rtol=0.02)


def test_clearance_follows_the_scenario_geometry():
    scenario = PAPER.replace(link_radius=0.1, obstacle_radius=0.05, obstacle_center=(0.2, 0.6))
    swerve = make_swerve_diagram(scenario)
    thetas = np.array([[0.5, 0.4], [1.0, -0.3], [np.pi / 2, 0.0]])
    expected = [centre_line_clearance(t, centre=(0.2, 0.6), pad=0.15) for t in thetas]
    np.testing.assert_allclose(clearance_along(swerve, thetas), expected, atol=5e-5, rtol=0.02)


def test_s1_covers_the_exact_joint_space_obstacle():
    obstacle = measure_joint_space_obstacle(n=300)
    print(
        f"\nS1 covers {100 * obstacle.coverage:.2f} % of the colliding configurations "
        f"({np.count_nonzero(obstacle.colliding)} of {obstacle.clearance.size} grid points "
        "collide); "
        f"{100 * obstacle.s1_free_share:.1f} % of S1 is free"
    )
    assert np.count_nonzero(obstacle.colliding) > 100
    assert obstacle.coverage >= 0.99
