"""The plant and scene stage: the arm and its obstacles in a MultibodyPlant and
SceneGraph, with the collision geometry the clearance is measured on."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Cylinder,
    GeometrySet,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex, FixedOffsetFrame, JointIndex, SpatialInertia

from swerve import urdf
from swerve.diagrams.arm_model import check_model, make_parser, shape_arm
from swerve.diagrams.drake_messages import (
    captured_warnings,
)
from swerve.diagrams.scenario import PAPER, Obstacle, Scenario
from swerve.systems.checks import ScenarioError, instance


@dataclasses.dataclass
class Scene:
    """What add_plant_and_scene returns.

    Attributes:
        plant, scene_graph: the simulated arm and its geometry.
        arm: the arm's model instance in ``plant``.
        arm_geometries, obstacle_geometries: their proximity GeometryIds.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph
    arm: object
    arm_geometries: list
    obstacle_geometries: list


def add_plant_and_scene(builder, scenario: Scenario) -> Scene:
    """Adds the arm of ``scenario.arm`` and its obstacles, finalized, with the
    arm's capsules at the link radius and each obstacle in its shape. The
    plant computes no contact between arm and obstacles: the obstacle is a
    region to stay out of, so a collision is measured (negative clearance)
    and reported, not resolved by stiff contact forces."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    return populate_scene(plant, scene_graph, scenario)


def populate_scene(
    plant: MultibodyPlant, scene_graph: SceneGraph, scenario: Scenario, *, simulated: bool = True
) -> Scene:
    """Loads the arm and the obstacles into an unfinalized plant registered
    with ``scene_graph``, finalizes it and shapes the collision geometry (as
    add_plant_and_scene; a planning model, e.g. a RobotDiagramBuilder's, is
    populated the same way with ``simulated=False``: its collision checker
    must see the arm-obstacle pairs that the simulated plant filters out)."""
    parser = make_parser(plant)
    arm = load_arm(parser, plant, scenario)
    # One model instance per obstacle: "obstacle", then "obstacle_1", ...
    parser.SetAutoRenaming(True)
    obstacle_bodies = []
    for obstacle in scenario.obstacles:
        (model,) = parser.AddModelsFromUrl(urdf.OBSTACLE_URL)
        body = plant.GetBodyByName("obstacle", model)
        plant.WeldFrames(plant.world_frame(), body.body_frame(), obstacle_pose(obstacle))
        obstacle_bodies.append(body)
    add_tip_frame(plant, scene_graph, arm)
    plant.Finalize()
    check_arm(plant, arm, scenario)
    arm_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(arm)]
    radius = scenario.arm.link_radius
    if radius is not None:
        _resize(
            scene_graph,
            plant,
            arm_bodies,
            lambda shape: (
                Capsule(radius, shape.length())
                if isinstance(shape, Capsule) and shape.radius() != radius
                else None
            ),
        )
    for body, obstacle in zip(obstacle_bodies, scenario.obstacles, strict=True):
        _shape_obstacle(scene_graph, plant, body, obstacle)
    if turns_in_plane(plant, arm):
        exact_cylinder_distances(scene_graph, plant, arm_bodies, obstacle_bodies)
    arm_geometries = [g for b in arm_bodies for g in plant.GetCollisionGeometriesForBody(b)]
    obstacle_geometries = [
        g for b in obstacle_bodies for g in plant.GetCollisionGeometriesForBody(b)
    ]
    # The arm's collisions with itself are no part of the problem: an arm's
    # own links may overlap (the Panda's do, at every pose), and simulated
    # they would push on each other with stiff contact forces.
    filters = CollisionFilterDeclaration().ExcludeWithin(GeometrySet(arm_geometries))
    if simulated:
        # The obstacle is a region to stay out of: a collision is measured
        # (negative clearance) and reported, not resolved by contact forces.
        filters.ExcludeBetween(GeometrySet(arm_geometries), GeometrySet(obstacle_geometries))
    scene_graph.collision_filter_manager().Apply(filters)
    return Scene(plant, scene_graph, arm, arm_geometries, obstacle_geometries)


def add_tip_frame(plant: MultibodyPlant, scene_graph: SceneGraph, arm):
    """Adds urdf.TIP_FRAME to the unfinalized plant: on the arm's outermost body
    (the child of the joint farthest from the base), at the far end of that
    body's collision capsule (its axis end farthest from the body's origin),
    or at the body's origin where it has no capsule."""
    joints = [plant.get_joint(JointIndex(i)) for i in plant.GetJointIndices(arm)]
    parent = {j.child_body().index(): j.parent_body().index() for j in joints}

    def depth(index):
        return 0 if index not in parent else 1 + depth(parent[index])

    body = plant.get_body(max(plant.GetBodyIndices(arm), key=depth))
    inspector = scene_graph.model_inspector()
    ends = [np.zeros(3)]
    for geometry in plant.GetCollisionGeometriesForBody(body):
        shape = inspector.GetShape(geometry)
        if isinstance(shape, Capsule):
            X_BG = inspector.GetPoseInFrame(geometry)
            ends += [X_BG @ np.array([0.0, 0.0, z * shape.length() / 2]) for z in (-1.0, 1.0)]
    tip = max(ends, key=np.linalg.norm)
    return plant.AddFrame(FixedOffsetFrame(urdf.TIP_FRAME, body.body_frame(), RigidTransform(tip)))


def check_arm(plant: MultibodyPlant, arm, scenario: Scenario) -> None:
    """Refuses an arm the method cannot drive: as many driven joints as the
    reference has, each revolute (load_arm refuses the others first)."""
    n = scenario.num_joints
    if plant.num_positions(arm) != n or plant.num_actuated_dofs(arm) != n:
        names = [plant.get_joint(j).name() for j in plant.GetJointIndices(arm)]
        driven = [name for name in names if plant.GetJointByName(name, arm).num_velocities()]
        raise ScenarioError(
            "arm.urdf",
            scenario.arm.urdf,
            f"the arm drives {plant.num_positions(arm)} joints ({', '.join(driven) or 'none'}) and "
            f"the reference moves {n}: give one waypoint coordinate per driven joint, or name "
            "the joints to drive in arm.joints",
        )


def load_arm(parser: Parser, plant: MultibodyPlant, scenario: Scenario):
    """Loads the scenario's arm into an unfinalized plant and shapes it as the
    scenario's [arm] table says: the joints not driven welded at their
    positions, the base welded to the world, and every driven joint given an
    actuator where the model has no transmission for it (the controller's
    torque is then a generalized force on that joint). The model is checked
    first, once (load_model), and its dynamics at the scenario's start pose
    (check_dynamics): a model the method cannot use raises ScenarioError
    naming arm.urdf and Drake's reason, before the plant is touched."""
    check_model(scenario)
    with captured_warnings():  # said once, by load_model
        return shape_arm(parser, plant, scenario.arm)


def obstacle_pose(obstacle: Obstacle) -> RigidTransform:
    """The obstacle's body pose in the world: at its centre, turned so that
    its shape's own z axis is the cylinder's axis (or the box's rpy or yaw)."""
    p = np.asarray(obstacle.position, dtype=float)
    if obstacle.axis is not None:
        z = np.asarray(obstacle.axis, dtype=float) / np.linalg.norm(obstacle.axis)
        return RigidTransform(RotationMatrix.MakeFromOneVector(z, 2), p)
    if obstacle.rpy is not None:
        return RigidTransform(RollPitchYaw(*obstacle.rpy), p)
    return RigidTransform(p)


def _resize(scene_graph, plant, bodies, make_shape):
    """Replaces each proximity geometry of ``bodies`` by make_shape(old)."""
    inspector = scene_graph.model_inspector()
    for body in bodies:
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            shape = make_shape(inspector.GetShape(geometry_id))
            if shape is not None:
                scene_graph.ChangeShape(plant.get_source_id(), geometry_id, shape)


def _shape_obstacle(scene_graph, plant, body, obstacle: Obstacle) -> None:
    """Gives the obstacle's collision and visual geometry its shape: the
    URDF's cylinder resized (length 1 m unless given), a box of the given
    sides (1 m tall when two are given) and yaw (its body is posed by
    obstacle_pose), or a sphere."""
    inspector = scene_graph.model_inspector()
    geometries = list(plant.GetCollisionGeometriesForBody(body)) + list(
        plant.GetVisualGeometriesForBody(body)
    )
    for geometry_id in geometries:
        old = inspector.GetShape(geometry_id)
        height = old.length() if isinstance(old, Cylinder) else 1.0
        if obstacle.shape == "box":
            sx, sy, *sz = obstacle.size
            X_FG = RigidTransform(RotationMatrix.MakeZRotation(obstacle.yaw))
            shape = Box(sx, sy, sz[0] if sz else height)
            scene_graph.ChangeShape(plant.get_source_id(), geometry_id, shape, X_FG)
        elif obstacle.shape == "sphere":
            scene_graph.ChangeShape(plant.get_source_id(), geometry_id, Sphere(obstacle.radius))
        else:
            length = obstacle.length if obstacle.length is not None else height
            if not isinstance(old, Cylinder) or (old.radius(), old.length()) != (
                obstacle.radius,
                length,
            ):
                scene_graph.ChangeShape(
                    plant.get_source_id(), geometry_id, Cylinder(obstacle.radius, length)
                )


def _in_plane_round(shape, X_WG: RigidTransform) -> bool:
    """Whether a geometry is a sphere centred in the arm's plane (z = 0) or a
    capsule whose axis lies in it: then its distance to a vertical cylinder is
    its distance to a sphere of the cylinder's radius centred in the plane."""
    if abs(X_WG.translation()[2]) > 1e-12:
        return False
    if isinstance(shape, Sphere):
        return True
    return isinstance(shape, Capsule) and abs(X_WG.rotation().matrix()[2, 2]) < 1e-12


def turns_in_plane(plant: MultibodyPlant, arm) -> bool:
    """Whether every movable joint of the arm turns about the world's z axis
    (a planar arm, as the paper's): then its links stay in their planes."""
    context = plant.CreateDefaultContext()
    for index in plant.GetJointIndices(arm):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 0:
            continue
        if joint.type_name() != "revolute":
            return False
        R_WF = joint.frame_on_parent().CalcPoseInWorld(context).rotation().matrix()
        if abs(abs((R_WF @ np.asarray(joint.revolute_axis()))[2]) - 1.0) > 1e-9:
            return False
    return True


def exact_cylinder_distances(scene_graph, plant, arm_bodies, obstacle_bodies) -> None:
    """Gives each vertical obstacle cylinder centred in the arm's plane the
    proximity shape of a Sphere of its radius, where every arm collision
    geometry is in-plane round (``_in_plane_round``).

    For such an arm the two shapes are at the same signed distance, with the
    same witness points and normal, from every arm pose (the arm's nearest
    point to the cylinder's axis lies in the plane, where the cylinder's
    section is the sphere's), and Drake computes sphere-capsule and
    sphere-sphere distances in closed form, where capsule-cylinder goes to
    FCL's GJK, which errs intermittently: up to 3.3 mm at 34 mm clearance, on
    a quarter of the poses by more than 1 um (measured against the closed
    form; docs/baselines.md). The visual geometry stays the cylinder; the
    obstacle of any other arm keeps its cylinder. Only for an arm whose joints
    all turn about z (turns_in_plane): the arm's pose at q = 0 tells the rest."""
    context = plant.CreateDefaultContext()
    inspector = scene_graph.model_inspector()

    def poses(bodies):
        for body in bodies:
            X_WB = plant.EvalBodyPoseInWorld(context, body)
            for g in plant.GetCollisionGeometriesForBody(body):
                yield g, inspector.GetShape(g), X_WB @ inspector.GetPoseInFrame(g)

    if not all(_in_plane_round(shape, X) for _, shape, X in poses(arm_bodies)):
        return
    for g, shape, X_WG in poses(obstacle_bodies):
        vertical = abs(abs(X_WG.rotation().matrix()[2, 2]) - 1.0) < 1e-12
        if isinstance(shape, Cylinder) and vertical and abs(X_WG.translation()[2]) < 1e-12:
            scene_graph.ChangeShape(
                plant.get_source_id(), g, Sphere(shape.radius()), inspector.GetPoseInFrame(g)
            )


_LINK_RADII: dict = {}


def link_radius(scenario: Scenario) -> float:
    """The arm's link radius, m: arm.link_radius, or where it is absent the
    largest radius of the model's collision capsules (0.21 m for the paper's
    arm; 0 when it has none), what the figures pad the obstacles by."""
    if scenario.arm.link_radius is not None:
        return scenario.arm.link_radius
    key = scenario.arm.key()
    if key not in _LINK_RADII:
        plant = MultibodyPlant(time_step=0.0)
        scene_graph = SceneGraph()
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        arm = load_arm(make_parser(plant), plant, scenario)
        plant.Finalize()
        inspector = scene_graph.model_inspector()
        radii = [
            inspector.GetShape(g).radius()
            for b in plant.GetBodyIndices(arm)
            for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))
            if isinstance(inspector.GetShape(g), Capsule)
        ]
        _LINK_RADII[key] = max(radii, default=0.0)
    return _LINK_RADII[key]


def make_controller_plant(scenario: Scenario = PAPER) -> MultibodyPlant:
    """The controller-side model of the arm: the same model, shaped the same
    way (load_arm), alone, finalized."""
    instance("scenario", scenario, Scenario)
    plant = MultibodyPlant(time_step=0.0)
    load_arm(make_parser(plant), plant, scenario)
    plant.Finalize()
    return plant


def controller_model_context(controller_plant: MultibodyPlant, scale: float):
    """A context of the controller plant whose masses and inertias are
    ``scale`` times the URDF's, so its rho1, rho2, rho3 are ``scale`` times
    the plant's (each is linear in the masses and inertias); None for 1."""
    if scale == 1.0:
        return None
    context = controller_plant.CreateDefaultContext()
    for index in range(controller_plant.num_bodies()):
        body = controller_plant.get_body(BodyIndex(index))
        M = body.default_spatial_inertia()
        if M.get_mass() > 0:
            body.SetSpatialInertiaInBodyFrame(
                context, SpatialInertia(scale * M.get_mass(), M.get_com(), M.get_unit_inertia())
            )
    return context
