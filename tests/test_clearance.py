"""The SceneGraph clearance, and the ellipse S1 against the exact joint-space obstacle."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from swerve.analysis.joint_space import measure_joint_space_obstacle
from swerve.diagrams.scenario import PAPER, Obstacle
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram
from swerve.systems.clearance import core_feature, distance_curvature

from closed_form import centre_line_clearance, segment_nearest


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

    from swerve.diagrams.scene import _in_plane_round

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
        assert inspector.GetShape(proximity).radius() == PAPER.obstacles[0].radius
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
    scenario = PAPER.replace(
        obstacles=[Obstacle(center=(0.2, 0.6), radius=0.05)], **{"arm.link_radius": 0.1}
    )
    swerve = make_swerve_diagram(scenario)
    thetas = np.array([[0.5, 0.4], [1.0, -0.3], [np.pi / 2, 0.0]])
    expected = [centre_line_clearance(t, centre=(0.2, 0.6), pad=0.15) for t in thetas]
    np.testing.assert_allclose(clearance_along(swerve, thetas), expected, atol=1e-12)


def test_s1_covers_the_exact_joint_space_obstacle():
    obstacle = measure_joint_space_obstacle(grid=300)
    print(
        f"\nS1 covers {100 * obstacle.coverage:.2f} % of the colliding configurations "
        f"({np.count_nonzero(obstacle.colliding)} of {obstacle.clearance.size} grid points "
        "collide); "
        f"{100 * obstacle.s1_free_share:.1f} % of S1 is free"
    )
    assert np.count_nonzero(obstacle.colliding) > 100
    assert obstacle.coverage >= 0.99


def _moving_segment(t, motion):
    """The end A and direction u of a segment on a body whose origin moves at
    constant acceleration and which turns at a constant angular velocity w."""
    o0, v0, a0, w, R0, A_B = motion
    R = Rotation.from_rotvec(w * t) * R0
    return o0 + v0 * t + 0.5 * a0 * t * t + R.apply(A_B), R.apply([1.0, 0.0, 0.0])


def test_the_distance_curvature_is_the_second_derivative_of_the_distance():
    """d'' = n . a_P + distance_curvature(...), for a segment moving rigidly
    past a fixed point (its nearest point sliding or at an end), against
    second differences of the closed-form distance, in 3D."""
    rng = np.random.default_rng(3)
    length, h = 1.0, 1e-4
    checked = {"segment": 0, "point": 0}
    for _ in range(400):
        o0, v0, a0, w = (rng.normal(size=3) for _ in range(4))
        motion = (o0, v0, a0, w, Rotation.random(random_state=rng), rng.normal(size=3))
        c = 2.0 * rng.normal(size=3)
        ends = [_moving_segment(t, motion) for t in (-h, 0.0, h)]
        s, f = zip(*(segment_nearest(A, A + length * u, c) for A, u in ends), strict=True)
        interior = [1e-3 < x < 1.0 - 1e-3 for x in s]
        if len(set(interior)) > 1:
            continue  # the nearest point reaches an end within the difference
        A, u = ends[1]
        P = A + s[1] * length * u
        r = P - o0  # P fixed on the body: v = v0 + w x r, a = a0 + w x (w x r)
        v, a = v0 + np.cross(w, r), a0 + np.cross(w, np.cross(w, r))
        n = (P - c) / f[1]
        sliding = (u, np.cross(w, u)) if interior[1] else (None, None)
        second = (f[0] - 2.0 * f[1] + f[2]) / (h * h)
        assert n @ a + distance_curvature(n, v, f[1], *sliding) == pytest.approx(
            second, rel=1e-5, abs=1e-5
        )
        checked["segment" if interior[1] else "point"] += 1
    assert min(checked.values()) > 50, checked
    # A plane's normal does not turn: nothing beyond n . a_P.
    assert distance_curvature([0, 0, 1], [1.0, 2.0, 3.0], None) == 0.0


def test_core_features_of_the_shapes_swerve_builds():
    from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Sphere

    kind, point, axis = core_feature(Capsule(0.2, 1.0), [0.2, 0.0, 0.3])
    assert kind == "segment" and np.allclose(point, [0, 0, 0.3]) and np.allclose(axis, [0, 0, 1])
    kind, point, _ = core_feature(Capsule(0.2, 1.0), [0.0, 0.1, 0.6])  # past the axis' end
    assert kind == "point" and np.allclose(point, [0, 0, 0.5])
    assert core_feature(Sphere(0.1), [0.1, 0, 0])[0] == "point"
    kind, point, _ = core_feature(Cylinder(0.1, 1.0), [0.1, 0.0, 0.0])
    assert kind == "point" and np.allclose(point, 0.0)
    kind, point, _ = core_feature(Box(0.2, 0.1, 1.0), [-0.1, 0.05, 0.0])  # a vertical edge
    assert kind == "point" and np.allclose(point, [-0.1, 0.05, 0.0])
    assert core_feature(Box(0.2, 0.1, 1.0), [-0.1, 0.01, 0.0])[0] == "plane"  # a face
    assert core_feature(Ellipsoid(0.1, 0.2, 0.3), [0.1, 0, 0])[0] is None
