"""The plant and scene stage: the arm and its obstacles in a MultibodyPlant and
SceneGraph, with the collision geometry the clearance is measured on."""

from __future__ import annotations

import dataclasses
import os
import re

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Cylinder,
    Ellipsoid,
    GeometrySet,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex, FixedOffsetFrame, JointIndex, SpatialInertia

from swerve import urdf
from swerve.diagrams.budget import WallTimeExceeded
from swerve.diagrams.drake_messages import (
    captured_warnings,
    concerns_the_user,
    plain,
    replaced_inertia,
    warn_once,
)
from swerve.diagrams.scenario import PAPER, Arm, Obstacle, Scenario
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
    parser = _make_parser(plant)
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
        return _shape_arm(parser, plant, scenario.arm)


def check_model(scenario: Scenario) -> Model:
    """The scenario's arm, checked (load_model) and its dynamics evaluated at
    the scenario's start pose; what uses a model goes through it, a cached
    grid of the model included. Raises ScenarioError naming arm.urdf."""
    model = load_model(scenario.arm)
    check_dynamics(model, scenario.arm, scenario.theta_initial())
    return model


_MODELS: dict = {}

MODEL_ERRORS = (RuntimeError, ValueError, TypeError, IndexError, RecursionError, SystemExit)
"""What Drake raises on a model it cannot load: RuntimeError from the parser
and Finalize, SystemExit for a C++ assertion (pydrake turns DRAKE_DEMAND
into one), RecursionError for a loop walked link by link."""


@dataclasses.dataclass(frozen=True)
class Model:
    """The user's arm alone, as load_model checked it: its plant (with a
    SceneGraph, in a diagram of the two) and its model instance."""

    diagram: object
    plant: MultibodyPlant
    arm: object


def load_model(spec: Arm) -> Model:
    """The one guarded step every use of the user's model goes through:
    ``spec``'s model loaded alone into a new plant, shaped (load_arm's
    welds, base and actuators) and finalized, then checked to be one serial
    chain of driven joints whose dynamics Drake computes. Cached per model
    file (as it is on disk) and [arm] table. Drake's parse warnings are
    collected: those about tags it skips are dropped, the others said once
    (drake_messages.ModelWarning).

    Raises:
        ScenarioError: naming arm.urdf, the file and Drake's reason in one
            line, for any model Drake cannot load or the method cannot drive.
    """
    from pydrake.systems.framework import DiagramBuilder

    key = (spec.key(), _file_stamp(spec.urdf))
    if key in _MODELS:
        return _MODELS[key]
    path = _model_file(spec.urdf)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    with captured_warnings() as said:
        try:
            arm = _shape_arm(_make_parser(plant), plant, spec)
            plant.Finalize()
        except ScenarioError:
            raise
        except MODEL_ERRORS as err:
            raise _refusal(spec, err, said, path) from None
    _check_inertias(spec, said, path)
    _check_chain(plant, scene_graph, arm, spec)
    model = Model(builder.Build(), plant, arm)
    check_dynamics(model, spec, None)
    warn_once("arm.urdf", spec.urdf, said, path)
    if len(_MODELS) >= 16:
        _MODELS.clear()
    _MODELS[key] = model
    return model


def _check_inertias(spec: Arm, said: list, path) -> None:
    """Refuses a model where Drake warned that it replaced a link's mass or
    inertia (not physically valid in the file) by made-up ones."""
    replaced = replaced_inertia(said, path)
    if replaced:
        raise ScenarioError(
            "arm.urdf",
            spec.urdf,
            f"a link's mass or inertia is not physically valid, and Drake would simulate "
            f"made-up ones in its place: {replaced}; give every link a positive mass and "
            "moments of inertia that satisfy the triangle inequality",
        )


def _model_file(url: str) -> str | None:
    from swerve.urdf.robots import model_path

    try:
        return model_path(url)
    except (OSError, ValueError):
        return None


def _file_stamp(url: str):
    """What tells a model file's versions apart: its size and times."""
    try:
        info = os.stat(_model_file(url) or url)
    except (OSError, ValueError, TypeError):
        return None
    return (info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns)


def _refusal(spec: Arm, err: BaseException, said: list, path) -> ScenarioError:
    """Drake's reason for refusing the model, in one line."""
    reason = plain(err, path)
    if isinstance(err, RecursionError) or re.search(
        r"form one or more loops|already has joint", reason
    ):
        reason = (
            f"its links and joints form a kinematic loop, which no tree of joints models ({reason})"
        )
    elif "position limit" in reason:
        reason = limits_reason(path) or reason
    first = next((plain(m, path) for m in said if concerns_the_user(m)), None)
    if first and first not in reason:
        reason += f" (Drake warned first: {first})"
    return ScenarioError("arm.urdf", spec.urdf, f"Drake cannot load the model: {reason}")


def limits_reason(path) -> str | None:
    """The first joint of a URDF or SDFormat file whose lower position limit
    is above its upper one or not a number, said in words; None when none is
    found (or the file cannot be read as XML)."""
    import math
    import xml.etree.ElementTree as ElementTree

    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError, TypeError, ValueError):
        return None
    for joint in root.iter("joint"):
        for limit in joint.iter("limit"):
            lower = limit.get("lower", limit.findtext("lower"))
            upper = limit.get("upper", limit.findtext("upper"))
            try:
                low, high = float(lower), float(upper)
            except (TypeError, ValueError):
                continue
            if math.isnan(low) or math.isnan(high) or low > high:
                return (
                    f"joint {joint.get('name')}'s position limits are lower = {lower.strip()} and "
                    f"upper = {upper.strip()}: the lower must be a number at most the upper"
                )
    return None


def _check_chain(plant: MultibodyPlant, scene_graph, arm, spec: Arm) -> None:
    """Refuses a model with no links, or whose driven joints are not one
    serial chain (two of them on different branches of the tree: a body
    with two driven child joints, or two driven joints on sibling branches)."""
    bodies = plant.GetBodyIndices(arm)
    if not bodies:
        raise ScenarioError("arm.urdf", spec.urdf, "the model holds no links: it is no arm")
    if not any(plant.GetCollisionGeometriesForBody(plant.get_body(b)) for b in bodies):
        raise ScenarioError(
            "arm.urdf",
            spec.urdf,
            "the model has no collision geometry: the clearance to the obstacles, the fit and "
            "the checks are measured on it; give its links <collision> shapes",
        )
    if plant.num_constraints():
        raise ScenarioError(
            "arm.urdf",
            spec.urdf,
            "the model couples joints (a <mimic> joint, or another constraint), and the "
            "continuous-time plant the method runs simulates no constraints: drive the joints "
            "that lead (arm.joints), and the coupled ones are welded",
        )
    reach = model_reach(plant, scene_graph, arm)
    if not reach <= MAX_REACH:
        raise ScenarioError(
            "arm.urdf",
            spec.urdf,
            f"the model reaches up to {reach:.3g} m from its base (its joints' offsets and "
            f"collision shapes added up); at most {MAX_REACH:g} m is accepted: the obstacles' "
            "bounds, the distance queries' precision and the integrator are sized for arms",
        )
    driven = [plant.get_joint(j) for j in plant.GetJointIndices(arm)]
    driven = [j for j in driven if j.num_velocities() > 0]
    moved = {j.name(): set(plant.GetBodiesKinematicallyAffectedBy([j.index()])) for j in driven}
    driven.sort(key=lambda j: -len(moved[j.name()]))
    for outer, inner in zip(driven, driven[1:], strict=False):
        if inner.child_body().index() not in moved[outer.name()]:
            raise ScenarioError(
                "arm.urdf",
                spec.urdf,
                f"joints {outer.name()} and {inner.name()} are on different branches of the "
                "model's tree: the method drives one serial chain of joints; name the joints of "
                "one chain in arm.joints, and the others are welded",
            )


def bounding_radius(shape) -> float | None:
    """The radius of a sphere about the shape's frame that holds it, or None."""
    if isinstance(shape, Capsule):
        return 0.5 * shape.length() + shape.radius()
    if isinstance(shape, Cylinder):
        return float(np.hypot(0.5 * shape.length(), shape.radius()))
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Box):
        return 0.5 * float(np.linalg.norm([shape.width(), shape.depth(), shape.height()]))
    if isinstance(shape, Ellipsoid):
        return max(shape.a(), shape.b(), shape.c())
    return None


MAX_REACH = 100.0
"""m: the farthest an arm's links may reach from its base (the obstacles'
centres are bounded by 100 m too, systems.checks.BOUNDS)."""


def model_reach(plant: MultibodyPlant, scene_graph, arm) -> float:
    """An upper bound on how far the arm's links reach from its base, m:
    every joint's offsets on both its bodies, plus the farthest point of any
    body's collision shapes from its origin (a mesh counts by its pose)."""
    inspector = scene_graph.model_inspector()

    def extent(geometry) -> float:
        pose = inspector.GetPoseInFrame(geometry)
        radius = bounding_radius(inspector.GetShape(geometry)) or 0.0
        return float(np.linalg.norm(pose.translation())) + radius

    total = 0.0
    for index in plant.GetJointIndices(arm):
        joint = plant.get_joint(index)
        for frame in (joint.frame_on_parent(), joint.frame_on_child()):
            total += float(np.linalg.norm(frame.GetFixedPoseInBodyFrame().translation()))
    return total + max(
        (extent(g) for b in plant.GetBodyIndices(arm)
         for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))),
        default=0.0,
    )  # fmt: skip


def check_dynamics(model: Model, spec: Arm, theta) -> None:
    """Refuses a model whose dynamics Drake cannot compute at ``theta`` (its
    default pose when None, or of another size): a mass matrix that is not
    positive-definite (a link of zero mass or inertia on the driven chain)
    or not finite. Found here, before a run, not at its first step."""
    plant = model.plant
    context = plant.GetMyMutableContextFromRoot(model.diagram.CreateDefaultContext())
    where = "at the default pose"
    if theta is not None and len(theta) == plant.num_positions():
        plant.SetPositions(context, np.asarray(theta, dtype=float))
        where = f"at the start pose {np.round(theta, 4).tolist()}"
    plant.get_actuation_input_port().FixValue(context, np.zeros(plant.num_actuated_dofs()))
    try:
        M = plant.CalcMassMatrix(context)
        rates = plant.EvalTimeDerivatives(context).CopyToVector()
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        reason = "its mass matrix is not positive-definite (a link of the chain without mass)"
    except WallTimeExceeded:
        raise  # the command's budget ran out here: not the model's fault
    except (RuntimeError, ValueError) as err:
        reason = plain(err)
    else:
        if np.all(np.isfinite(M)) and np.all(np.isfinite(rates)):
            return
        reason = "its mass matrix or accelerations are not finite (a mass, inertia or pose)"
    raise ScenarioError(
        "arm.urdf", spec.urdf, f"Drake cannot compute its dynamics {where}: {reason}"
    )


def _shape_arm(parser: Parser, plant: MultibodyPlant, spec: Arm):
    """load_arm's loading and shaping, unguarded. Refuses floating and
    prismatic joints among the driven ones, naming them."""
    arm = _load_arm(parser, spec.urdf)
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(arm)]
    movable = [j for j in joints if j.num_velocities() > 0]
    names = [j.name() for j in movable]
    driven = list(spec.joints) if spec.joints is not None else names
    for name in driven:
        if name not in names:
            raise ScenarioError(
                "arm.joints", name, f"is not a movable joint of the model ({', '.join(names)})"
            )
    if driven != [name for name in names if name in driven]:
        raise ScenarioError(
            "arm.joints",
            list(driven),
            "must list the joints in the model's order ("
            + ", ".join(name for name in names if name in driven)
            + "): the state, the reference and the torques are in that order",
        )
    welded = dict(spec.welded or {})
    for name in welded:
        if name not in names or name in driven:
            raise ScenarioError(
                f"arm.welded.{name}",
                welded[name],
                "must name a movable joint of the model that arm.joints does not drive",
            )
    for joint in movable:
        if joint.name() in driven:
            if joint.type_name() != "revolute":
                raise ScenarioError(
                    "arm.urdf",
                    spec.urdf,
                    f"joint {joint.name()} is a {joint.type_name()} joint: the method drives "
                    "revolute joints only (the region, the squeeze and the joint-rate bound are "
                    "in joint angles); name the joints to drive in arm.joints, and the others "
                    "are welded",
                )
        else:
            _weld(plant, joint, welded.get(joint.name(), 0.0))
    _weld_base(plant, arm, spec)
    # (GetJointActuatorIndices(arm) is empty before Finalize: filter them all.)
    actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices()]
    actuated = {a.joint().name() for a in actuators if a.model_instance() == arm}
    for name in driven:
        if name not in actuated:
            plant.AddJointActuator(f"{name}_swerve", plant.GetJointByName(name, arm))
    return arm


def _weld(plant: MultibodyPlant, joint, position: float) -> None:
    """Replaces a joint by a weld at ``position`` (and drops its actuators)."""
    for index in plant.GetJointActuatorIndices():
        if plant.get_joint_actuator(index).joint().index() == joint.index():
            plant.RemoveJointActuator(plant.get_joint_actuator(index))
    if joint.num_positions() != 1:
        raise ScenarioError(
            "arm.joints", joint.name(), f"is a {joint.type_name()} joint, which cannot be welded"
        )
    for constraint in list(plant.GetConstraintIds()):
        # A <mimic> coupler (e.g. a gripper's second finger) blocks RemoveJoint.
        plant.RemoveConstraint(constraint)
    if joint.type_name() == "prismatic":
        X_FM = RigidTransform(position * np.asarray(joint.translation_axis()))
    elif joint.type_name() == "revolute":
        X_FM = RigidTransform(AngleAxis(position, np.asarray(joint.revolute_axis())), np.zeros(3))
    else:
        joint.set_default_positions([position])
        X_FM = joint.GetDefaultPose()
    parent, child = joint.frame_on_parent(), joint.frame_on_child()
    plant.RemoveJoint(joint)
    plant.WeldFrames(parent, child, X_FM)


def _weld_base(plant: MultibodyPlant, arm, spec: Arm) -> None:
    """Welds the arm's base body (``base``, or its one root) to the world,
    unless the model attaches itself to the world. Any other free body (a
    floating joint, which Drake leaves free, or no joint at all) is refused:
    the arm must be one chain fixed to the world."""
    base = spec.base
    bodies = plant.GetBodyIndices(arm)
    joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
    children = {j.child_body().index() for j in joints}
    attached = any(
        j.parent_body().index() == plant.world_body().index() and j.child_body().index() in bodies
        for j in joints
    )
    roots = [b for b in bodies if b not in children]
    if base is not None:
        if not plant.HasBodyNamed(base, arm):
            names = ", ".join(plant.get_body(b).name() for b in bodies)
            raise ScenarioError("arm.base", base, f"is not a body of the model ({names})")
        body = plant.GetBodyByName(base, arm)
        if body.index() not in roots:
            raise ScenarioError("arm.base", base, "is moved by a joint; the base is a root body")
        roots.remove(body.index())
    elif roots and not attached:
        body = plant.get_body(roots.pop(0))
    else:
        body = None
    if roots:
        names = ", ".join(plant.get_body(b).name() for b in roots)
        raise ScenarioError(
            "arm.urdf",
            spec.urdf,
            f"body {names} is free (a floating joint, or no joint to the rest of the arm): the "
            "method drives one chain of revolute joints fixed to the world",
        )
    if body is not None:
        plant.WeldFrames(plant.world_frame(), body.body_frame())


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


def _make_parser(plant: MultibodyPlant) -> Parser:
    from swerve.urdf.robots import add_robot_packages

    parser = Parser(plant)
    urdf.add_package(parser.package_map())
    add_robot_packages(parser.package_map())  # the optional model collection, if installed
    return parser


def _load_arm(parser: Parser, url: str):
    models = parser.AddModelsFromUrl(url) if "://" in url else parser.AddModels(url)
    if len(models) != 1:
        raise ScenarioError(
            "arm.urdf", url, f"the file holds {len(models)} models; an arm's file holds one"
        )
    return models[0]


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
        arm = load_arm(_make_parser(plant), plant, scenario)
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
    load_arm(_make_parser(plant), plant, scenario)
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
