"""The arm models beyond the paper's: the planar 3-link arm and the 3-joint
spatial arm shipped in swerve.urdf, and the Franka Panda of the optional
collection example-robot-data (skipped where it is not installed)."""

import os

import numpy as np
import pytest
from pydrake.geometry import Capsule, Cylinder, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import MultibodyForces, PrismaticJoint, RevoluteJoint
from pydrake.systems.framework import DiagramBuilder

from swerve import urdf
from swerve.urdf import robots

THREE_LINK_URL = "package://swerve/three_link_arm.urdf"
SPATIAL_URL = "package://swerve/spatial_arm.urdf"
GRAVITY = 9.81


def _load(url, plant=None):
    """The model at ``url`` in a finalized continuous plant (a new one unless given)."""
    plant = plant or MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    urdf.add_package(parser.package_map())
    (model,) = parser.AddModelsFromUrl(url)
    plant.Finalize()
    return plant, model


def _moving_joints(plant, model):
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(model)]
    return [j for j in joints if j.num_velocities() > 0]


def _capsules(plant, inspector, body):
    return [
        inspector.GetShape(g)
        for g in plant.GetCollisionGeometriesForBody(body)
        if isinstance(inspector.GetShape(g), Capsule)
    ]


@pytest.mark.parametrize("name", ["three_link_arm.urdf", "spatial_arm.urdf"])
def test_the_models_ship_with_the_package(name):
    """Each file sits in swerve.urdf's folder (package-data "*.urdf")."""
    assert os.path.isfile(os.path.join(urdf.MODELS_DIR, name))


# The arms: URL, link lengths (joint to joint, joint to tip), axes in the
# parent joint frame, position limits and effort limit.
ARMS = {
    "three_link": dict(
        url=THREE_LINK_URL,
        lengths=[0.25, 0.20, 0.15],
        masses=[4.0, 3.0, 2.0],
        axes=[[0, 0, 1]] * 3,
        lower=[-1e10] * 3,
        upper=[1e10] * 3,
        effort=1000.0,
    ),
    "spatial": dict(
        url=SPATIAL_URL,
        lengths=[0.35, 0.30],
        masses=[1.0, 3.0, 2.0],
        axes=[[0, 0, 1], [0, 1, 0], [0, 1, 0]],
        lower=[-2.9, -1.6, -2.6],
        upper=[2.9, 1.6, 2.6],
        effort=200.0,
    ),
}


@pytest.mark.parametrize("arm", ARMS)
def test_joints_actuators_and_limits(arm):
    spec = ARMS[arm]
    plant, model = _load(spec["url"])
    assert plant.num_positions() == 3
    assert plant.num_velocities() == 3
    assert plant.num_actuated_dofs() == 3
    np.testing.assert_array_equal(plant.MakeActuationMatrix(), np.eye(3))
    joints = _moving_joints(plant, model)
    assert [j.name() for j in joints] == ["joint1", "joint2", "joint3"]
    for joint, axis in zip(joints, spec["axes"], strict=True):
        assert joint.type_name() == RevoluteJoint.kTypeName
        np.testing.assert_array_equal(joint.revolute_axis(), axis)
        assert joint.default_damping() == pytest.approx(0.1)
    np.testing.assert_array_equal(plant.GetPositionLowerLimits(), spec["lower"])
    np.testing.assert_array_equal(plant.GetPositionUpperLimits(), spec["upper"])
    for index in plant.GetJointActuatorIndices(model):
        assert plant.get_joint_actuator(index).effort_limit() == spec["effort"]
    # The base is welded to the world: no floating joint was added.
    assert plant.GetBodyByName("base").index() in {
        b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())
    }


@pytest.mark.parametrize("arm", ARMS)
def test_inertias_are_physically_valid(arm):
    plant, model = _load(ARMS[arm]["url"])
    masses = []
    for index in plant.GetBodyIndices(model):
        M = plant.get_body(index).default_spatial_inertia()
        assert M.IsPhysicallyValid()
        assert M.CalcRotationalInertia().CouldBePhysicallyValid()
        if M.get_mass() > 0:
            masses.append(M.get_mass())
    assert masses == ARMS[arm]["masses"]


def test_three_link_inertials_are_uniform_rods():
    plant, _ = _load(THREE_LINK_URL)
    for i, (length, mass) in enumerate(
        zip(ARMS["three_link"]["lengths"], ARMS["three_link"]["masses"], strict=True), 1
    ):
        M = plant.GetBodyByName(f"link{i}").default_spatial_inertia()
        np.testing.assert_allclose(M.get_com(), [length / 2, 0, 0])
        I_Bcm = M.Shift(M.get_com()).CalcRotationalInertia()
        assert I_Bcm.get_moments()[2] == pytest.approx(mass * length**2 / 12)


@pytest.mark.parametrize("arm", ARMS)
def test_each_link_with_length_has_a_capsule_on_its_centre_line(arm):
    """A capsule of radius 0.05 from the link's joint to the next joint (or
    the tip), along the link's +x; the spatial arm's yaw shaft (inside the
    fixed column) has no length and no collision geometry."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    _, model = _load(ARMS[arm]["url"], plant)
    inspector = scene_graph.model_inspector()
    lengths = ARMS[arm]["lengths"]
    links = [f"link{i}" for i in range(4 - len(lengths), 4)]
    for name, length in zip(links, lengths, strict=True):
        body = plant.GetBodyByName(name, model)
        (geometry,) = plant.GetCollisionGeometriesForBody(body)
        shape = inspector.GetShape(geometry)
        assert isinstance(shape, Capsule)
        assert shape.radius() == 0.05
        assert shape.length() == pytest.approx(length)
        X_BG = inspector.GetPoseInFrame(geometry)
        ends = [X_BG @ np.array([0, 0, s * length / 2]) for s in (-1, 1)]
        np.testing.assert_allclose(sorted(e[0] for e in ends), [0, length], atol=1e-12)
        np.testing.assert_allclose([e[1:] for e in ends], np.zeros((2, 2)), atol=1e-12)
    others = [
        plant.get_body(i)
        for i in plant.GetBodyIndices(model)
        if plant.get_body(i).name() not in links
    ]
    assert all(not plant.GetCollisionGeometriesForBody(b) for b in others)


def _tip(plant, q, tip_link, tip_length):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return plant.CalcPointsPositions(
        context,
        plant.GetFrameByName(tip_link),
        np.array([[tip_length], [0.0], [0.0]]),
        plant.world_frame(),
    ).ravel()


def test_three_link_forward_kinematics():
    plant, _ = _load(THREE_LINK_URL)
    q = np.array([0.3, -0.7, 1.1])
    angles = np.cumsum(q)
    lengths = np.array(ARMS["three_link"]["lengths"])
    expected = [lengths @ np.cos(angles), lengths @ np.sin(angles), 0.0]
    np.testing.assert_allclose(_tip(plant, q, "link3", 0.15), expected, atol=1e-12)
    np.testing.assert_allclose(_tip(plant, np.zeros(3), "link3", 0.15), [0.6, 0, 0], atol=1e-12)


def test_spatial_forward_kinematics():
    """Yaw q1 about z at the base, then pitch q2, q3 about y 0.3 m up: a
    positive pitch turns the arm down (its +x towards -z)."""
    plant, _ = _load(SPATIAL_URL)
    np.testing.assert_allclose(_tip(plant, np.zeros(3), "link3", 0.30), [0.65, 0, 0.3], atol=1e-12)
    q1, q2, q3 = 0.4, 0.5, -1.2
    reach = 0.35 * np.cos(q2) + 0.30 * np.cos(q2 + q3)
    height = 0.3 - 0.35 * np.sin(q2) - 0.30 * np.sin(q2 + q3)
    expected = [reach * np.cos(q1), reach * np.sin(q1), height]
    np.testing.assert_allclose(
        _tip(plant, np.array([q1, q2, q3]), "link3", 0.30), expected, atol=1e-12
    )


def test_spatial_gravity_torques():
    """Horizontal at zero: the pitch joints hold the arm's weight, the yaw none."""
    plant, _ = _load(SPATIAL_URL)
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    tau = plant.CalcInverseDynamics(context, np.zeros(3), forces)
    expected = -GRAVITY * np.array([0.0, 3.0 * 0.175 + 2.0 * 0.50, 2.0 * 0.15])
    np.testing.assert_allclose(tau, expected, atol=1e-9)


# --- The optional collection ------------------------------------------------


def test_missing_robot_message_says_how_to_install():
    message = robots.missing_robot_message(robots.PANDA_URL)
    assert robots.PANDA_URL in message
    assert 'pip install "swerve[robots]"' in message
    assert "pip install example-robot-data" in message


def test_the_collection_is_not_found_where_it_is_not_installed(monkeypatch, tmp_path):
    def not_installed(name):
        raise robots.importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(robots.importlib.metadata, "distribution", not_installed)
    monkeypatch.setattr(
        robots.sysconfig, "get_paths", lambda: {"purelib": str(tmp_path), "platlib": str(tmp_path)}
    )
    assert robots.example_robot_data_dir() is None
    plant = MultibodyPlant(time_step=0.0)
    package_map = Parser(plant).package_map()
    assert robots.add_robot_packages(package_map) is False
    assert not package_map.Contains(robots.EXAMPLE_ROBOT_DATA)


needs_collection = pytest.mark.skipif(
    robots.example_robot_data_dir() is None,
    reason=robots.missing_robot_message(robots.PANDA_URL),
)

PANDA_ARM_LIMITS = {
    "panda_joint1": (-2.8973, 2.8973),
    "panda_joint2": (-1.7628, 1.7628),
    "panda_joint3": (-2.8973, 2.8973),
    "panda_joint4": (-3.0718, -0.0698),
    "panda_joint5": (-2.8973, 2.8973),
    "panda_joint6": (-0.0175, 3.7525),
    "panda_joint7": (-2.8973, 2.8973),
}


@pytest.fixture(scope="module")
def panda():
    """The Panda in a plant registered with a SceneGraph, unfinalized."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    assert robots.add_robot_packages(parser.package_map())
    (model,) = parser.AddModelsFromUrl(robots.PANDA_URL)
    return plant, scene_graph, model


@needs_collection
def test_add_robot_packages_registers_once():
    root = robots.example_robot_data_dir()
    assert os.path.isfile(os.path.join(root, "robots/panda_description/urdf/panda_collision.urdf"))
    package_map = Parser(MultibodyPlant(time_step=0.0)).package_map()
    assert robots.add_robot_packages(package_map)
    assert robots.add_robot_packages(package_map)  # a second call adds nothing
    assert package_map.GetPath(robots.EXAMPLE_ROBOT_DATA) == root


@needs_collection
def test_panda_joints_and_limits(panda):
    plant, _, model = panda
    joints = _moving_joints(plant, model)
    arm = [j for j in joints if j.type_name() == RevoluteJoint.kTypeName]
    fingers = [j for j in joints if j.type_name() == PrismaticJoint.kTypeName]
    assert len(joints) == 9
    assert {j.name(): (j.position_lower_limit(), j.position_upper_limit()) for j in arm} == (
        PANDA_ARM_LIMITS
    )
    assert all(np.isfinite(j.position_lower_limits()).all() for j in arm)
    assert all(np.isfinite(j.position_upper_limits()).all() for j in arm)
    assert {j.name(): (j.position_lower_limit(), j.position_upper_limit()) for j in fingers} == {
        "panda_finger_joint1": (0.0, 0.04),
        "panda_finger_joint2": (0.0, 0.04),
    }
    # No <transmission>: Drake adds no actuator. The right finger <mimic>s the
    # left one: a coupler constraint.
    assert plant.num_actuators() == 0
    assert plant.num_constraints() == 1
    # The file does not weld the base to the world.
    assert plant.GetBodyByName("panda_link0").index() not in {
        b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())
    }
    assert plant.HasFrameNamed("panda_link8") and plant.HasFrameNamed("panda_hand_tcp")


@needs_collection
def test_panda_collision_geometry_is_spheres_and_cylinders(panda):
    plant, scene_graph, model = panda
    inspector = scene_graph.model_inspector()
    kinds = {}
    for index in plant.GetBodyIndices(model):
        body = plant.get_body(index)
        for geometry in plant.GetCollisionGeometriesForBody(body):
            kinds.setdefault(body.name(), set()).add(type(inspector.GetShape(geometry)))
    assert set().union(*kinds.values()) == {Sphere, Cylinder}
    with_geometry = {f"panda_link{i}" for i in range(8)} | {"panda_hand"}
    assert set(kinds) == with_geometry | {"panda_leftfinger", "panda_rightfinger"}


@needs_collection
def test_panda_reduces_to_a_welded_7_joint_arm():
    """Fingers welded shut, the base welded, an actuator per arm joint: the
    7-joint arm that the controller drives, with its gravity torques."""
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    robots.add_robot_packages(parser.package_map())
    (model,) = parser.AddModelsFromUrl(robots.PANDA_URL)
    for constraint in plant.GetConstraintIds():  # the fingers' <mimic>
        plant.RemoveConstraint(constraint)
    for joint in _moving_joints(plant, model):
        if joint.type_name() == PrismaticJoint.kTypeName:
            parent, child = joint.frame_on_parent(), joint.frame_on_child()
            plant.RemoveJoint(joint)
            plant.WeldFrames(parent, child, RigidTransform())
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0"), RigidTransform())
    for joint in _moving_joints(plant, model):
        plant.AddJointActuator(f"{joint.name()}_motor", joint)
    plant.Finalize()
    assert plant.num_positions() == plant.num_actuated_dofs() == 7
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, [0, -0.785, 0, -2.356, 0, 1.571, 0.785])
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    tau = plant.CalcInverseDynamics(context, np.zeros(7), forces)
    np.testing.assert_allclose(tau, -plant.CalcGravityGeneralizedForces(context), atol=1e-9)
    assert abs(tau[3]) > 10.0  # the elbow holds the forearm
