"""The diagram factory: the paper's Figure 2 around a MultibodyPlant of the arm.

make_swerve_diagram builds it in stages, each a short function named for what
it adds (as Drake's hardware_sim and the course's MakeHardwareStation do):
the plant and scene (swerve.diagrams.scene), the controller
(swerve.diagrams.controller: the variant's blocks), sensing, actuation, the
clearance monitor, the loggers and the visualisation.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.geometry import Role, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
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

from swerve.diagrams.arm_model import bounding_radius
from swerve.diagrams.controller import SwerveController, add_swerve_controller
from swerve.diagrams.scenario import MAX_SAMPLES, PAPER, Scenario
from swerve.diagrams.scene import (
    Scene,
    add_plant_and_scene,
    controller_model_context,
    make_controller_plant,
    turns_in_plane,
)
from swerve.diagrams.variants import VariantSpec
from swerve.systems.checks import ScenarioError, instance, joint_points, number
from swerve.systems.clearance import ClearanceMonitor
from swerve.systems.timer import EvaluationTimer

__all__ = [
    "DEFAULT_LOG_PERIOD",
    "SwerveController",
    "SwerveDiagram",
    "add_swerve_controller",
    "controller_model_context",
    "make_controller_plant",
    "make_swerve_diagram",
]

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
        blocks: the systems by name: the controller's (reference, eta, psi,
            feedback_time_scaling, pd, linearizing_torque; a baseline's
            clock and controller) and clearance.
        loggers: VectorLogSinks by the signal they log (state, torque,
            clearance, and the controller's outputs: x_state,
            desired_state, s, s_feedback, tau, theta_d, theta_r; slack).
        scenario, variant: what it was built for; ``spec`` the variant's VariantSpec.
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
    spec: VariantSpec
    visualizers: list = dataclasses.field(default_factory=list)

    @property
    def variant(self) -> str:
        return self.spec.name


def check_log_period(log_period, duration: float) -> float:
    """A loggers' period: >= 0 (0: every step), at most MAX_SAMPLES samples in
    ``duration``; raises ScenarioError naming log_period."""
    period = number("log_period", log_period, low=0, low_open=False)
    if period > 0 and duration / period > MAX_SAMPLES:
        raise ScenarioError(
            "log_period",
            log_period,
            f"gives more than {MAX_SAMPLES:.0e} samples in {duration:g} s; lengthen it, or 0 "
            "to log every step",
        )
    return period


def check_diagram_arguments(scenario, *, log_period, meshcat, controller_plant) -> None:
    """Checks make_swerve_diagram's arguments before Drake sees them; raises
    ScenarioError naming the one refused."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError("scenario", type(scenario).__name__, "must be a Scenario")
    if log_period is not None:
        check_log_period(log_period, scenario.duration)
    if meshcat is not None and not hasattr(meshcat, "SetObject"):
        raise ScenarioError("meshcat", type(meshcat).__name__, "must be a pydrake Meshcat or None")
    if controller_plant is not None and not isinstance(controller_plant, MultibodyPlant):
        raise ScenarioError(
            "controller_plant", type(controller_plant).__name__, "must be a MultibodyPlant or None"
        )


def make_swerve_diagram(
    scenario: Scenario = PAPER,
    *,
    variant: str | None = None,
    meshcat=None,
    log_period: float | None = DEFAULT_LOG_PERIOD,
    controller_plant: MultibodyPlant | None = None,
    time_controller: bool = False,
) -> SwerveDiagram:
    """Builds the paper's Figure 2 as a Drake Diagram.

    Args:
        scenario: the arm, obstacles, regions, reference and gains.
        variant: one of swerve.diagrams.variants.METHODS ("none",
            "feedforward", "full", "governed" or a baseline); None takes the
            scenario's.
        meshcat: a pydrake Meshcat to visualize in, or None.
        log_period: the loggers' sampling period, s; 0 logs every
            integrator step; None builds no loggers (e.g. for a legible
            diagram picture).
        controller_plant: the controller's model of the arm; defaults to the
            scenario's URDF (a perfect model).
        time_controller: time every evaluation of the controller's torque (an
            EvaluationTimer between the controller and the actuation).

    Raises:
        ScenarioError: an argument refused, or a model the method cannot use.
    """
    check_diagram_arguments(
        scenario, log_period=log_period, meshcat=meshcat, controller_plant=controller_plant
    )
    builder = DiagramBuilder()
    scene = add_plant_and_scene(builder, scenario)  # the plant and scene
    plant, scene_graph = scene.plant, scene.scene_graph
    controller = add_swerve_controller(
        builder,
        plant,
        scene_graph,
        scenario,
        variant,
        arm=scene.arm,
        controller_plant=controller_plant,
    )
    # Sensing, actuation, the clearance monitor, the loggers and the visualisation.
    clearance, loggers = _add_around(
        builder, scenario, scene, controller, time_controller, log_period
    )
    visualizers = _add_visualizers(builder, scene.scene_graph, meshcat)
    return _built(builder, scenario, scene, controller, clearance, loggers, visualizers)


def _built(builder, scenario, scene, controller, clearance, loggers, visualizers) -> SwerveDiagram:
    """The diagram built, named for its variant, with its handles."""
    diagram = builder.Build()
    diagram.set_name(f"swerve_{controller.spec.name}")
    return SwerveDiagram(
        diagram=diagram,
        plant=scene.plant,
        scene_graph=scene.scene_graph,
        arm=scene.arm,
        controller_plant=controller.controller_plant,
        blocks=controller.blocks | {"clearance": clearance},
        loggers=loggers,
        scenario=scenario,
        spec=controller.spec,
        visualizers=visualizers,
    )


def _add_around(builder, scenario: Scenario, scene: Scene, controller, time_controller, log_period):
    """Sensing, actuation, the clearance monitor and the loggers around the
    controller: (the clearance monitor, the loggers)."""
    measured = _add_sensing(builder, scenario, scene)
    builder.Connect(measured, controller.estimated_state)
    if controller.geometry_query is not None:
        builder.Connect(scene.scene_graph.get_query_output_port(), controller.geometry_query)
    actuation = _add_timer(builder, scene, controller) if time_controller else controller.actuation
    applied = _add_actuation(builder, scenario, scene, actuation)
    clearance = _add_clearance(builder, scene)
    signals = {
        "state": scene.plant.get_state_output_port(scene.arm),
        "torque": applied,
        "clearance": clearance.GetOutputPort("clearance"),
    } | controller.outputs
    return clearance, _add_loggers(builder, signals, log_period)


def _add_sensing(builder, scenario: Scenario, scene: Scene):
    """The measured state: the plant's, or with white Gaussian noise on theta
    and theta_dot redrawn every sensor period (deterministic: the default seed)."""
    state = scene.plant.get_state_output_port(scene.arm)
    if scenario.sensor.noise is None:
        return state
    n = scene.plant.num_multibody_states(scene.arm)
    sigma = np.repeat(np.asarray(scenario.sensor.noise, dtype=float), n // 2)
    noise = builder.AddNamedSystem(
        "sensor_noise", RandomSource(RandomDistribution.kGaussian, n, scenario.sensor.period)
    )
    scale = builder.AddNamedSystem("noise_level", Gain(sigma))
    adder = builder.AddNamedSystem("measured_state", Adder(2, n))
    builder.Connect(noise.get_output_port(), scale.get_input_port())
    builder.Connect(state, adder.get_input_port(0))
    builder.Connect(scale.get_output_port(), adder.get_input_port(1))
    return adder.get_output_port()


def _add_actuation(builder, scenario: Scenario, scene: Scene, actuation):
    """The torque the plant gets: saturated at the torque limit, and sampled
    and held every control period for a digital controller. Returns it."""
    applied = actuation
    limits = scenario.torque_limits()
    if limits is not None:
        # The limits are per joint; the actuation is in the actuators' order.
        limits = scene.plant.MakeActuationMatrix().T @ np.array(limits)
        saturation = builder.AddNamedSystem("torque_limit", Saturation(-limits, limits))
        builder.Connect(applied, saturation.get_input_port())
        applied = saturation.get_output_port()
    if scenario.control.period is not None:
        hold = builder.AddNamedSystem(
            "zero_order_hold",
            ZeroOrderHold(scenario.control.period, scene.plant.num_actuated_dofs(scene.arm)),
        )
        builder.Connect(applied, hold.get_input_port())
        applied = hold.get_output_port()
    builder.Connect(applied, scene.plant.get_actuation_input_port(scene.arm))
    return applied


def _add_timer(builder, scene: Scene, controller: SwerveController):
    """An EvaluationTimer on the controller's torque; returns its output."""
    timer = builder.AddNamedSystem(
        "controller_timer", EvaluationTimer(scene.plant.num_actuated_dofs(scene.arm))
    )
    builder.Connect(controller.actuation, timer.get_input_port())
    controller.blocks["controller_timer"] = timer
    return timer.get_output_port()


def _add_clearance(builder, scene: Scene):
    """The ClearanceMonitor on SceneGraph's query: the arm's signed distance
    to the nearest obstacle."""
    clearance = builder.AddNamedSystem(
        "clearance", ClearanceMonitor(scene.arm_geometries, scene.obstacle_geometries)
    )
    builder.Connect(
        scene.scene_graph.get_query_output_port(), clearance.GetInputPort("geometry_query")
    )
    return clearance


def _add_loggers(builder, signals: dict, log_period) -> dict[str, VectorLogSink]:
    """One LogVectorOutput per signal (none for log_period None)."""
    loggers = {}
    for name, port in signals.items() if log_period is not None else ():
        logger = LogVectorOutput(port, builder, log_period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger
    return loggers


def _add_visualizers(builder, scene_graph, meshcat) -> list:
    """With a meshcat: the model's own look, and the collision geometry the
    clearance is measured on (the capsules at their true radius,
    translucent), so a 1 cm clearance looks like 1 cm."""
    if meshcat is None:
        return []
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Rgba

    collision = MeshcatVisualizerParams(
        role=Role.kProximity, prefix="collision", default_color=Rgba(0.3, 0.5, 0.9, 0.35)
    )
    return [
        MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        ),
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, collision),
    ]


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
    instance("swerve", swerve, SwerveDiagram)
    points = joint_points("thetas", thetas, swerve.plant.num_positions(swerve.arm))
    scratch = ClearanceScratch(swerve)
    return np.array([scratch(theta) for theta in points], dtype=float)


def arm_reach(swerve: SwerveDiagram, samples: int = 73) -> float:
    """The farthest any point of the arm's collision geometry gets from the
    base (joint 1's axis), m, over theta2 (theta1 only turns the arm).

    Read from the model, not assumed: each geometry's bounding sphere, posed
    with the plant. A point of the arm then moves at most 2 reach |d theta|_1
    for a joint step d theta (its distance from either axis is at most twice
    the reach). Shapes without a closed-form bound (meshes) fall back to 2 m.
    """
    plant, arm = swerve.plant, swerve.arm
    if plant.num_positions(arm) != 2 or not turns_in_plane(plant, arm):
        return chain_reach(swerve)
    inspector = swerve.scene_graph.model_inspector()
    context = plant.CreateDefaultContext()
    reach = 0.0
    for q2 in np.linspace(-np.pi, np.pi, samples):
        plant.SetPositions(context, arm, [0.0, q2])
        for _, _, p, radius in _bounding_spheres(plant, arm, inspector, context):
            if radius is None:
                return 2.0
            reach = max(reach, float(np.hypot(p[0], p[1])) + radius)
    return reach


def _bounding_spheres(plant, arm, inspector, context):
    """(body, its pose, the centre, the radius or None) of every collision
    geometry's bounding sphere of the arm, posed at the context."""
    for index in plant.GetBodyIndices(arm):
        body = plant.get_body(index)
        X_WB = plant.EvalBodyPoseInWorld(context, body)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            radius = bounding_radius(inspector.GetShape(geometry_id))
            yield body, X_WB, (X_WB @ inspector.GetPoseInFrame(geometry_id)).translation(), radius


def chain_reach(swerve: SwerveDiagram) -> float:
    """An upper bound on the distance of any point of the arm's collision
    geometry from the world origin, m, over every pose, for any serial arm:
    along the chain, the distances from each joint's origin to the next
    (fixed by the links) add up, plus each body's geometry about its joint's
    origin (bounding spheres; 2 m for shapes without one). Every joint axis
    passes within that bound of the origin, so a point moves at most
    2 reach |d theta|_1 for a joint step d theta, as arm_reach says."""
    plant, arm = swerve.plant, swerve.arm
    inspector = swerve.scene_graph.model_inspector()
    context = plant.CreateDefaultContext()
    parent_joint = {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        parent_joint[joint.child_body().index()] = joint

    def origin(body):
        return plant.EvalBodyPoseInWorld(context, body).translation()

    @functools.cache
    def chain(index) -> float:
        """The chain's length from the world origin to the body's origin."""
        joint = parent_joint.get(index)
        if joint is None or joint.parent_body().index() == plant.world_body().index():
            return float(np.linalg.norm(origin(plant.get_body(index))))
        parent = joint.parent_body()
        step = np.linalg.norm(origin(plant.get_body(index)) - origin(parent))
        return chain(parent.index()) + float(step)

    reach = 0.0
    for body, X_WB, p, radius in _bounding_spheres(plant, arm, inspector, context):
        if radius is None:
            return 2.0
        reach = max(
            reach, chain(body.index()) + float(np.linalg.norm(p - X_WB.translation())) + radius
        )
    return reach
