"""The SceneGraph clearance, and the ellipse S1 against the exact joint-space obstacle."""

import dataclasses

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
    # The cylinder's proximity shape is a sphere of its radius in the arm's
    # plane (exact_cylinder_distances): Drake's closed form, to round-off.
    np.testing.assert_allclose(measured, expected, atol=1e-12)


def test_an_in_plane_arm_measures_a_cylinder_as_a_sphere_in_its_plane():
    from pydrake.geometry import Cylinder, Role, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    from swerve.diagrams.swerve_diagram import _in_plane_round

    first = PAPER.obstacles[0]
    scenario = PAPER.replace(obstacles=[first, dataclasses.replace(first, center=(-0.7, 0.0))])
    swerve = make_swerve_diagram(scenario)
    inspector, plant = swerve.scene_graph.model_inspector(), swerve.plant
    for index in plant.GetBodyIndices(
        plant.GetModelInstanceByName("obstacle")
    ) + plant.GetBodyIndices(plant.GetModelInstanceByName("obstacle_1")):
        body = plant.get_body(index)
        (proximity,) = plant.GetCollisionGeometriesForBody(body)
        (visual,) = plant.GetVisualGeometriesForBody(body)
        assert isinstance(inspector.GetShape(proximity), Sphere)
        assert inspector.GetShape(proximity).radius() == PAPER.obstacle_radius
        assert isinstance(inspector.GetShape(visual), Cylinder)
        assert inspector.GetProperties(visual, Role.kIllustration) is not None
    # What keeps the cylinder: a geometry out of the plane, or not round.
    from pydrake.geometry import Box, Capsule

    level, tilted = (
        RigidTransform([0.1, 0.0, 0.0]),
        RigidTransform(RotationMatrix.MakeXRotation(0.3)),
    )
    assert _in_plane_round(
        Capsule(0.1, 0.3), RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2))
    )
    assert _in_plane_round(Sphere(0.1), level)
    assert not _in_plane_round(Capsule(0.1, 0.3), tilted)
    assert not _in_plane_round(Sphere(0.1), RigidTransform([0.0, 0.0, 0.2]))
    assert not _in_plane_round(Box(0.1, 0.1, 0.1), level)


def test_the_clearance_is_smooth_along_a_path_where_fcl_jumped():
    # A pose where FCL's capsule-cylinder GJK gave 34.34 / 37.68 / 34.56 mm
    # for neighbouring poses 1e-5 rad apart (found by the potential-field
    # baseline, which chattered on it).
    from swerve.diagrams.scenario import Obstacle

    scenario = PAPER.replace(obstacles=[Obstacle(center=(-0.3434, 0.7138), radius=0.1126)])
    swerve = make_swerve_diagram(scenario)
    u = np.linspace(0.0, 1.0, 41)[:, None]
    thetas = np.array([1.513942, 0.198147]) + u * np.array([-6.5e-5, 1.3e-4])
    measured = clearance_along(swerve, thetas)
    expected = [
        centre_line_clearance(t, centre=(-0.3434, 0.7138), pad=0.21 + 0.1126) for t in thetas
    ]
    np.testing.assert_allclose(measured, expected, atol=1e-12)


def test_clearance_follows_the_scenario_geometry():
    scenario = PAPER.replace(link_radius=0.1, obstacle_radius=0.05, obstacle_center=(0.2, 0.6))
    swerve = make_swerve_diagram(scenario)
    thetas = np.array([[0.5, 0.4], [1.0, -0.3], [np.pi / 2, 0.0]])
    expected = [centre_line_clearance(t, centre=(0.2, 0.6), pad=0.15) for t in thetas]
    np.testing.assert_allclose(clearance_along(swerve, thetas), expected, atol=1e-12)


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
