"""The diagram factory: the paper's Figure 2 around a MultibodyPlant of the arm."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Cylinder,
    Ellipsoid,
    GeometrySet,
    Role,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex, SpatialInertia
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    Gain,
    LogVectorOutput,
    RandomSource,
    Saturation,
    VectorLogSink,
    ZeroOrderHold,
)

from swerve import urdf
from swerve.diagrams.scenario import (
    BASELINES,
    PAPER,
    Obstacle,
    Scenario,
    check_variant_supported,
)
from swerve.systems.baselines import BaselineController
from swerve.systems.checks import ScenarioError
from swerve.systems.clearance import ClearanceMonitor
from swerve.systems.control import LinearizingTorque, PdController, check_gains
from swerve.systems.reference import ReferenceGenerator
from swerve.systems.time_scaling import (
    FeedbackTimeScaling,
    FeedforwardTimeScaling,
    RateGovernedTimeScaling,
)
from swerve.systems.transform import CoordinateTransform

DEFAULT_LOG_PERIOD = 0.0
"""Loggers sample at the end of every integrator step (Drake's default for
LogVectorOutput): the samples follow the error-controlled steps, dense where
the motion is fast, and logging never shortens a step. A period > 0 samples
uniformly instead, and caps every step at that period."""


@dataclasses.dataclass
class SwerveDiagram:
    """What make_swerve_diagram returns: the diagram and handles into it.

    Attributes:
        diagram: the built Diagram.
        plant, scene_graph: the simulated arm and its geometry.
        arm: the arm's model instance in ``plant``.
        controller_plant: the controller's own model of the arm (M, k).
        blocks: the Figure 2 systems by name (reference, eta, psi,
            feedback_time_scaling, pd, linearizing_torque, clearance).
        loggers: VectorLogSinks by the port they log (state, torque,
            x_state, desired_state, s, s_feedback, clearance, tau, theta_d,
            theta_r).
        scenario, variant: what it was built for.
        visualizers: with a meshcat, the MeshcatVisualizers of the
            illustration geometry and of the collision geometry; else empty.
    """

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    arm: object
    controller_plant: MultibodyPlant
    blocks: dict
    loggers: dict[str, VectorLogSink]
    scenario: Scenario
    variant: str
    visualizers: list = dataclasses.field(default_factory=list)


def _make_parser(plant: MultibodyPlant) -> Parser:
    parser = Parser(plant)
    urdf.add_package(parser.package_map())
    return parser


def _load_arm(parser: Parser, url: str):
    if "://" in url:
        (arm,) = parser.AddModelsFromUrl(url)
    else:
        (arm,) = parser.AddModels(url)
    return arm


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
    URDF's cylinder resized, or a box of the given sides and yaw (the same
    height, 1 m, centred on the arm's plane)."""
    inspector = scene_graph.model_inspector()
    geometries = list(plant.GetCollisionGeometriesForBody(body)) + list(
        plant.GetVisualGeometriesForBody(body)
    )
    for geometry_id in geometries:
        old = inspector.GetShape(geometry_id)
        height = old.length() if isinstance(old, Cylinder) else 1.0
        if obstacle.shape == "box":
            sx, sy = obstacle.size
            X_FG = RigidTransform(RotationMatrix.MakeZRotation(obstacle.yaw))
            scene_graph.ChangeShape(plant.get_source_id(), geometry_id, Box(sx, sy, height), X_FG)
        elif not isinstance(old, Cylinder) or old.radius() != obstacle.radius:
            scene_graph.ChangeShape(
                plant.get_source_id(), geometry_id, Cylinder(obstacle.radius, height)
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
    obstacle of any other arm keeps its cylinder."""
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


def make_controller_plant(scenario: Scenario = PAPER) -> MultibodyPlant:
    """The controller-side model of the arm: the same URDF, alone, finalized."""
    plant = MultibodyPlant(time_step=0.0)
    _load_arm(_make_parser(plant), scenario.arm_url)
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


def make_swerve_diagram(
    scenario: Scenario = PAPER,
    *,
    variant: str | None = None,
    meshcat=None,
    log_period: float | None = DEFAULT_LOG_PERIOD,
    controller_plant: MultibodyPlant | None = None,
) -> SwerveDiagram:
    """Builds the paper's Figure 2 as a Drake Diagram.

    Args:
        scenario: the arm, obstacle, region, reference and gains.
        variant: "none" (no time scaling), "feedforward" (eta only),
            "full" (eta and the feedback time scales s1, s2 of the paper) or
            "governed" (eta and the rate-governed feedback time scale); None
            takes the scenario's.
        meshcat: a pydrake Meshcat to visualize in, or None.
        log_period: the loggers' sampling period, s; 0 logs every
            integrator step; None builds no loggers (e.g. for a legible
            diagram picture).
        controller_plant: the controller's model of the arm; defaults to the
            scenario's URDF (a perfect model).
    """
    variant = check_variant_supported(
        scenario, scenario.variant if variant is None else variant, key="variant"
    )
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    parser = _make_parser(plant)
    arm = _load_arm(parser, scenario.arm_url)
    # One model instance per obstacle: "obstacle", then "obstacle_1", ...
    parser.SetAutoRenaming(True)
    obstacle_bodies = []
    for obstacle in scenario.obstacles:
        (model,) = parser.AddModelsFromUrl(urdf.OBSTACLE_URL)
        body = plant.GetBodyByName("obstacle", model)
        cx, cy = obstacle.center
        plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform([cx, cy, 0.0]))
        obstacle_bodies.append(body)
    plant.Finalize()
    if plant.num_positions(arm) != 2 or plant.num_actuated_dofs(arm) != 2:
        raise ScenarioError(
            "arm.urdf",
            scenario.arm_url,
            "the arm must have 2 actuated joints (revolute, with transmissions); it has "
            f"{plant.num_positions(arm)} positions and {plant.num_actuated_dofs(arm)} actuators",
        )
    check_planar_arm(plant, arm, scenario.arm_url)
    arm_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(arm)]
    _resize(
        scene_graph,
        plant,
        arm_bodies,
        lambda shape: (
            Capsule(scenario.link_radius, shape.length())
            if isinstance(shape, Capsule) and shape.radius() != scenario.link_radius
            else None
        ),
    )
    for body, obstacle in zip(obstacle_bodies, scenario.obstacles, strict=True):
        _shape_obstacle(scene_graph, plant, body, obstacle)
    exact_cylinder_distances(scene_graph, plant, arm_bodies, obstacle_bodies)

    if controller_plant is None:
        controller_plant = make_controller_plant(scenario)
    transform = scenario.transform()
    reference = builder.AddNamedSystem("reference", ReferenceGenerator(transform, scenario.path()))
    eta = builder.AddNamedSystem(
        "eta",
        FeedforwardTimeScaling(
            transform,
            scenario.vmax,
            enabled=variant in ("feedforward", "full", "governed"),  # baselines: tau = t
            period=scenario.control_period,
            feedback_clock=variant == "governed",
        ),
    )
    psi = builder.AddNamedSystem("psi", CoordinateTransform(transform, plant.num_positions(arm)))
    if variant == "governed":
        feedback = builder.AddNamedSystem(
            "feedback_time_scaling",
            RateGovernedTimeScaling(scenario.vmax, q=scenario.governor_q),
        )
    else:
        feedback = builder.AddNamedSystem(
            "feedback_time_scaling",
            # The paper's scales: one region, polar output (check_variant_supported).
            FeedbackTimeScaling(scenario.region, scenario.gamma, enabled=variant == "full"),
        )
    baseline = variant in BASELINES
    if not baseline:
        pd = builder.AddNamedSystem(
            "pd",
            PdController(scenario.kp, scenario.kd, acceleration_feedforward=variant == "governed"),
        )
        torque = builder.AddNamedSystem(
            "linearizing_torque",
            LinearizingTorque(
                controller_plant,
                model_context=controller_model_context(controller_plant, scenario.model_scale),
            ),
        )
    arm_geometries = [g for b in arm_bodies for g in plant.GetCollisionGeometriesForBody(b)]
    obstacle_geometries = [
        g for b in obstacle_bodies for g in plant.GetCollisionGeometriesForBody(b)
    ]
    # The obstacle is a region to stay out of, not a body to push against: the
    # plant computes no contact with it, so a collision is measured (negative
    # clearance, `collided`) and reported, not resolved by stiff contact forces.
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(
            GeometrySet(arm_geometries), GeometrySet(obstacle_geometries)
        )
    )
    clearance = builder.AddNamedSystem(
        "clearance",
        ClearanceMonitor(arm_geometries, obstacle_geometries),
    )
    if baseline:
        # The controller plant's body and the geometry's pose in it, for
        # each arm geometry: the witness point's Jacobian comes from there.
        inspector = scene_graph.model_inspector()
        frames = {}
        for b in arm_bodies:
            frame = controller_plant.GetBodyByName(b.name()).body_frame()
            for g in plant.GetCollisionGeometriesForBody(b):
                frames[g] = (frame, inspector.GetPoseInFrame(g))
        torque = builder.AddNamedSystem(
            "controller",
            BaselineController(
                variant,
                controller_plant,
                [(a, o) for a in arm_geometries for o in obstacle_geometries],
                frames,
                {g: inspector.GetShape(g).Clone() for g in arm_geometries + obstacle_geometries},
                *check_gains(scenario.kp, scenario.kd),
                scenario.vmax,
            ),
        )

    connect = builder.Connect
    connect(eta.GetOutputPort("tau"), reference.GetInputPort("tau"))
    connect(reference.GetOutputPort("reference"), eta.GetInputPort("reference"))
    state = plant.get_state_output_port(arm)
    measured = state
    if scenario.sensor_noise is not None:
        # White Gaussian noise on the measured theta and theta_dot, redrawn
        # every sensor period (deterministic: the default seed).
        n = plant.num_multibody_states(arm)
        sigma = np.repeat(np.asarray(scenario.sensor_noise, dtype=float), n // 2)
        noise = builder.AddNamedSystem(
            "sensor_noise",
            RandomSource(RandomDistribution.kGaussian, n, scenario.noise_period),
        )
        scale = builder.AddNamedSystem("noise_level", Gain(sigma))
        adder = builder.AddNamedSystem("measured_state", Adder(2, n))
        connect(noise.get_output_port(), scale.get_input_port())
        connect(state, adder.get_input_port(0))
        connect(scale.get_output_port(), adder.get_input_port(1))
        measured = adder.get_output_port()
    connect(measured, psi.GetInputPort("state"))
    connect(measured, torque.GetInputPort("estimated_state"))
    connect(psi.GetOutputPort("x_state"), feedback.GetInputPort("x_state"))
    if baseline:
        connect(reference.GetOutputPort("theta_r_state"), torque.GetInputPort("reference_state"))
        connect(scene_graph.get_query_output_port(), torque.GetInputPort("geometry_query"))
    else:
        connect(psi.GetOutputPort("x_state"), pd.GetInputPort("x_state"))
        connect(eta.GetOutputPort("desired_state"), pd.GetInputPort("desired_state"))
        connect(feedback.GetOutputPort("s_feedback"), pd.GetInputPort("s_feedback"))
        connect(pd.GetOutputPort("v"), torque.GetInputPort("v"))
        connect(feedback.GetOutputPort("feedback_terms"), torque.GetInputPort("feedback_terms"))
        connect(psi.GetOutputPort("linearization"), torque.GetInputPort("linearization"))
    if variant == "governed":
        connect(psi.GetOutputPort("linearization"), feedback.GetInputPort("linearization"))
        connect(feedback.GetOutputPort("s_feedback"), eta.GetInputPort("s_feedback"))
        connect(eta.GetOutputPort("desired_acceleration"), pd.GetInputPort("desired_acceleration"))
    applied = torque.GetOutputPort("actuation")
    limits = scenario.torque_limits()
    if limits is not None:
        saturation = builder.AddNamedSystem(
            "torque_limit", Saturation(-np.array(limits), np.array(limits))
        )
        connect(applied, saturation.get_input_port())
        applied = saturation.get_output_port()
    if scenario.control_period is not None:
        # A digital controller: the torque is sampled every period and held.
        hold = builder.AddNamedSystem(
            "zero_order_hold",
            ZeroOrderHold(scenario.control_period, plant.num_actuated_dofs(arm)),
        )
        connect(applied, hold.get_input_port())
        applied = hold.get_output_port()
    connect(applied, plant.get_actuation_input_port(arm))
    connect(scene_graph.get_query_output_port(), clearance.GetInputPort("geometry_query"))

    sources = {
        "state": state,
        "torque": applied,
        "x_state": psi.GetOutputPort("x_state"),
        "desired_state": eta.GetOutputPort("desired_state"),
        "s": eta.GetOutputPort("s"),
        "s_feedback": feedback.GetOutputPort("s_feedback"),
        "clearance": clearance.GetOutputPort("clearance"),
        "tau": eta.GetOutputPort("tau"),
        "theta_d": eta.GetOutputPort("theta_d"),
        "theta_r": reference.GetOutputPort("theta_r"),
    }
    if baseline:
        sources["slack"] = torque.GetOutputPort("slack")
    loggers = {}
    for name, port in sources.items() if log_period is not None else ():
        logger = LogVectorOutput(port, builder, log_period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger

    visualizers = []
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Rgba

        # The model's own look, and the collision geometry the clearance is
        # measured on (the capsules at their true radius, translucent), so a
        # 1 cm clearance looks like 1 cm.
        visualizers.append(
            MeshcatVisualizer.AddToBuilder(
                builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
            )
        )
        visualizers.append(
            MeshcatVisualizer.AddToBuilder(
                builder,
                scene_graph,
                meshcat,
                MeshcatVisualizerParams(
                    role=Role.kProximity,
                    prefix="collision",
                    default_color=Rgba(0.3, 0.5, 0.9, 0.35),
                ),
            )
        )

    diagram = builder.Build()
    diagram.set_name(f"swerve_{variant}")
    blocks = dict(
        reference=reference,
        eta=eta,
        psi=psi,
        feedback_time_scaling=feedback,
        clearance=clearance,
    )
    blocks |= dict(controller=torque) if baseline else dict(pd=pd, linearizing_torque=torque)
    return SwerveDiagram(
        diagram=diagram,
        plant=plant,
        scene_graph=scene_graph,
        arm=arm,
        controller_plant=controller_plant,
        blocks=blocks,
        loggers=loggers,
        scenario=scenario,
        variant=variant,
        visualizers=visualizers,
    )


class ClearanceScratch:
    """The ClearanceMonitor's signed distance with the arm posed at a theta:
    ``scratch(theta)``. Uses the diagram's own plant, SceneGraph and monitor on
    a scratch context, so a posed path (e.g. the undeformed reference) is
    measured with exactly the geometry query of the closed-loop run."""

    def __init__(self, swerve: SwerveDiagram):
        self._swerve = swerve
        self._context = swerve.diagram.CreateDefaultContext()
        self._plant_context = swerve.plant.GetMyMutableContextFromRoot(self._context)
        self._port = swerve.blocks["clearance"].GetOutputPort("clearance")
        self._monitor_context = swerve.blocks["clearance"].GetMyContextFromRoot(self._context)

    def __call__(self, theta) -> float:
        self._swerve.plant.SetPositions(self._plant_context, self._swerve.arm, theta)
        return float(self._port.Eval(self._monitor_context)[0])


def clearance_along(swerve: SwerveDiagram, thetas) -> np.ndarray:
    """The ClearanceMonitor's signed distance with the arm posed at each theta."""
    scratch = ClearanceScratch(swerve)
    return np.array([scratch(theta) for theta in thetas], dtype=float)


def _bounding_radius(shape) -> float | None:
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


def arm_reach(swerve: SwerveDiagram, samples: int = 73) -> float:
    """The farthest any point of the arm's collision geometry gets from the
    base (joint 1's axis), m, over theta2 (theta1 only turns the arm).

    Read from the model, not assumed: each geometry's bounding sphere, posed
    with the plant. A point of the arm then moves at most 2 reach |d theta|_1
    for a joint step d theta (its distance from either axis is at most twice
    the reach). Shapes without a closed-form bound (meshes) fall back to 2 m.
    """
    plant, arm = swerve.plant, swerve.arm
    inspector = swerve.scene_graph.model_inspector()
    context = plant.CreateDefaultContext()
    reach = 0.0
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(arm)]
    for q2 in np.linspace(-np.pi, np.pi, samples):
        plant.SetPositions(context, arm, [0.0, q2])
        for body in bodies:
            X_WB = plant.EvalBodyPoseInWorld(context, body)
            for geometry_id in plant.GetCollisionGeometriesForBody(body):
                radius = _bounding_radius(inspector.GetShape(geometry_id))
                if radius is None:
                    return 2.0
                p = (X_WB @ inspector.GetPoseInFrame(geometry_id)).translation()
                reach = max(reach, float(np.hypot(p[0], p[1])) + radius)
    return reach


def check_start(swerve: SwerveDiagram) -> None:
    """Raises ScenarioError if the arm starts in collision with an obstacle."""
    theta = swerve.scenario.theta_initial()
    clearance = clearance_along(swerve, [theta])[0]
    if clearance < 0:
        raise ScenarioError(
            "initial.theta",
            theta.tolist(),
            f"the arm starts in collision with the obstacle (clearance {clearance:.4f} m); "
            "start it clear of the obstacle",
        )


def check_scenario(scenario: Scenario) -> None:
    """Everything about a scenario that needs the models, checked without
    simulating: the arm's URDF loads as a 2-joint actuated arm of revolute
    joints about the plane's normal, the arm does not start in collision, and
    the region passes the checks of SPEC section 8 (region_fit.check_region).
    Raises ScenarioError."""
    from swerve.diagrams.region_fit import check_region

    try:
        swerve = make_swerve_diagram(scenario, log_period=None)
    except ScenarioError:
        raise
    except (RuntimeError, ValueError) as err:
        raise ScenarioError("arm.urdf", scenario.arm_url, f"could not be used: {err}") from None
    check_start(swerve)
    check_region(scenario)


def check_planar_arm(plant: MultibodyPlant, arm, url: str) -> None:
    """Refuses an arm whose joints are not revolute about the plane's normal
    (the world z axis): psi and the clearance live in the plane of theta."""
    from pydrake.multibody.tree import JointIndex

    context = plant.CreateDefaultContext()
    for index in plant.GetJointIndices(arm):
        joint = plant.get_joint(JointIndex(index))
        if joint.num_velocities() == 0:
            continue  # welds
        if joint.type_name() != "revolute":
            raise ScenarioError(
                "arm.urdf",
                url,
                f"joint {joint.name()!r} is {joint.type_name()}: the method needs revolute "
                "joints about the plane's normal",
            )
        R_WF = joint.frame_on_parent().CalcPoseInWorld(context).rotation().matrix()
        axis = R_WF @ np.asarray(joint.revolute_axis())
        if abs(abs(axis[2]) - 1.0) > 1e-9:
            raise ScenarioError(
                "arm.urdf",
                url,
                f"joint {joint.name()!r} turns about {np.round(axis, 4).tolist()} in the world, "
                "not about the plane's normal (0, 0, 1): the arm must move in the x-y plane",
            )
