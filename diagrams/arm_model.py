"""The arm's model: a URDF (or SDFormat) file loaded into a MultibodyPlant as
an arm the method can drive, with one guarded step that turns whatever
Drake or the file gets wrong into one ScenarioError naming the file and what
to change (docs/failure_paths.md).

load_model parses the file, shapes the arm (the joints it drives, those it
welds, its base), checks its chain, its inertias, its reach and its
dynamics, and caches the result per file and its contents.
"""

from __future__ import annotations

import dataclasses
import os
import re

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import (
    Box,
    Capsule,
    Cylinder,
    Ellipsoid,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant

from swerve import urdf
from swerve.diagrams.budget import WallTimeExceeded
from swerve.diagrams.drake_messages import (
    captured_warnings,
    concerns_the_user,
    plain,
    replaced_inertia,
    warn_once,
)
from swerve.diagrams.scenario import Arm, Scenario
from swerve.systems.checks import ScenarioError

_MODELS: dict = {}
"""Loaded models, per file and its contents (load_model)."""


def check_model(scenario: Scenario) -> Model:
    """The scenario's arm, checked (load_model) and its dynamics evaluated at
    the scenario's start pose; what uses a model goes through it, a cached
    grid of the model included. Raises ScenarioError naming arm.urdf."""
    model = load_model(scenario.arm)
    check_dynamics(model, scenario.arm, scenario.theta_initial())
    return model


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
            arm = shape_arm(make_parser(plant), plant, spec)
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


def shape_arm(parser: Parser, plant: MultibodyPlant, spec: Arm):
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


def make_parser(plant: MultibodyPlant) -> Parser:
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
