"""The controller stage: Swerve's controller (or a baseline) added into a
caller's DiagramBuilder, around the caller's plant.

    controller = add_swerve_controller(builder, plant, scene_graph, PAPER, "governed")
    builder.Connect(plant.get_state_output_port(), controller.estimated_state)
    builder.Connect(controller.actuation, plant.get_actuation_input_port())

What the controller is made of comes from the variant's VariantSpec
(swerve.diagrams.variants): Swerve's variants build the reference, eta, psi,
the feedback time scaling, the PD law and the linearizing torque of the
paper's Figure 2; a baseline builds the reference on a plain clock and its
BaselineController, nothing else.
"""

from __future__ import annotations

import dataclasses

from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import PassThrough

from swerve.diagrams.scenario import Scenario, check_variant_supported
from swerve.diagrams.scene import controller_model_context, make_controller_plant
from swerve.diagrams.variants import VariantSpec, spec_of
from swerve.systems.baselines import BaselineController
from swerve.systems.checks import ScenarioError, instance
from swerve.systems.control import LinearizingTorque, PdController, check_gains
from swerve.systems.reference import Clock, ReferenceGenerator
from swerve.systems.time_scaling import (
    FeedbackTimeScaling,
    FeedforwardTimeScaling,
    RateGovernedTimeScaling,
)
from swerve.systems.transform import CoordinateTransform


@dataclasses.dataclass
class SwerveController:
    """What add_swerve_controller returns: the ports to connect and the blocks.

    Attributes:
        estimated_state: input, the arm's measured (theta, theta_dot).
        actuation: output, the joint torques for the plant's actuation input.
        geometry_query: input for SceneGraph's query output, for a baseline
            that measures distances itself; None for Swerve's variants.
        blocks: the controller's systems by name (reference, eta, psi,
            feedback_time_scaling, pd, linearizing_torque; or clock and
            controller for a baseline).
        outputs: the controller's signals to log, by name (x_state,
            desired_state, s, s_feedback, tau, theta_d, theta_r; or theta_r
            and slack for a baseline).
        spec: the variant it was built for.
        controller_plant: the controller's own model of the arm (M, k).
    """

    estimated_state: InputPort
    actuation: OutputPort
    geometry_query: InputPort | None
    blocks: dict
    outputs: dict[str, OutputPort]
    spec: VariantSpec
    controller_plant: MultibodyPlant


def add_swerve_controller(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scene_graph,
    scenario: Scenario,
    variant: str | None = None,
    *,
    arm=None,
    controller_plant: MultibodyPlant | None = None,
) -> SwerveController:
    """Adds the controller of ``variant`` (the scenario's when None) for the
    arm ``arm`` of a finalized ``plant`` (the plant's one model instance with
    joints when None), and returns its ports unconnected.

    Args:
        builder: the caller's DiagramBuilder, which holds ``plant``.
        plant, scene_graph: the arm's plant (finalized) and its SceneGraph;
            a baseline measures the distances from the arm's collision
            geometry to every other collision geometry in it.
        scenario: the reference, the regions, V_max and the gains.
        variant: one of swerve.diagrams.variants.METHODS.
        arm: the arm's model instance in ``plant``.
        controller_plant: the controller's model of the arm; by default the
            scenario's arm model (a perfect model of the scenario's arm).

    ``diffik`` plans on its own model of the scenario's scene (its arm and
    obstacles, for Drake's collision checker), not on ``plant``, and its
    command starts at the scenario's initial state at rest.

    Raises:
        ScenarioError: a variant the scenario's psi does not support, or a
            plant whose arm cannot be told.
    """
    instance("builder", builder, DiagramBuilder)
    spec, arm = _checked_inputs(plant, scene_graph, scenario, variant, arm, controller_plant)
    n = plant.num_positions(arm)
    if controller_plant is None:
        controller_plant = make_controller_plant(scenario)
    state = builder.AddNamedSystem("estimated_state", PassThrough(2 * n))
    reference = builder.AddNamedSystem(
        "reference", ReferenceGenerator(scenario.transform(), scenario.path())
    )
    add = _add_swerve_blocks
    if spec.baseline is not None:
        add = _add_diffik if spec.diffik else _add_baseline
    blocks, outputs, query, actuation = add(
        _Stage(builder, scenario, spec, plant, scene_graph, arm, controller_plant, state, reference)
    )
    return SwerveController(
        estimated_state=state.get_input_port(),
        actuation=actuation,
        geometry_query=query,
        blocks={"reference": reference} | blocks,
        outputs={"theta_r": reference.GetOutputPort("theta_r")} | outputs,
        spec=spec,
        controller_plant=controller_plant,
    )


def _checked_inputs(plant, scene_graph, scenario, variant, arm, controller_plant):
    """(the variant's spec, the arm's model instance) of add_swerve_controller's
    arguments, each checked; raises ScenarioError naming the one that is wrong."""
    instance("plant", plant, MultibodyPlant)
    instance("scene_graph", scene_graph, SceneGraph)
    instance("scenario", scenario, Scenario)
    if controller_plant is not None:
        instance("controller_plant", controller_plant, MultibodyPlant)
    if arm is not None:
        instance("arm", arm, ModelInstanceIndex, "a ModelInstanceIndex of the plant")
    key = "control.variant" if variant is None else "variant"
    name = scenario.control.variant if variant is None else variant
    spec = spec_of(check_variant_supported(scenario, name, key=key), key)
    if not plant.is_finalized():
        raise ScenarioError("plant", plant.get_name(), "must be finalized (plant.Finalize())")
    arm = _default_arm(plant) if arm is None else arm
    n = plant.num_positions(arm)
    if n != scenario.num_joints or plant.num_velocities(arm) != n:
        raise ScenarioError(
            "plant",
            plant.get_name(),
            f"its arm ({plant.GetModelInstanceName(arm)}) has {n} positions and the scenario's "
            f"reference moves {scenario.num_joints} joints: give the plant of the scenario's arm",
        )
    return spec, arm


@dataclasses.dataclass
class _Stage:
    """What each of the controller's stages below builds from."""

    builder: DiagramBuilder
    scenario: Scenario
    spec: VariantSpec
    plant: MultibodyPlant
    scene_graph: SceneGraph
    arm: object
    controller_plant: MultibodyPlant
    state: object  # the PassThrough of the estimated state
    reference: ReferenceGenerator


def _default_arm(plant: MultibodyPlant):
    """The plant's one model instance with joints."""
    moving = [
        ModelInstanceIndex(i)
        for i in range(plant.num_model_instances())
        if plant.num_positions(ModelInstanceIndex(i)) > 0
    ]
    if len(moving) != 1:
        names = ", ".join(plant.GetModelInstanceName(m) for m in moving) or "none"
        raise ScenarioError(
            "arm", names, "the plant must hold one model instance with joints, or pass arm="
        )
    return moving[0]


def _feedback_system(scenario: Scenario, spec: VariantSpec):
    """The feedback time scaling: the governed scale, or the paper's s1, s2
    of (28)-(32) (disabled: s1 = s2 = 1, a = 0, B = I)."""
    control, n = scenario.control, scenario.num_joints
    if spec.governed:
        return RateGovernedTimeScaling(control.vmax, q=control.governor_q, num_joints=n)
    # The paper's scales: one region, polar output (check_variant_supported).
    region = scenario.regions[0] if spec.paper_scales else None
    return FeedbackTimeScaling(region, control.gamma, enabled=spec.paper_scales, num_joints=n)


def _add_swerve_blocks(stage: _Stage):
    """Figure 2: eta, psi, the feedback time scaling, the PD law (37) and the
    linearizing torque (27), wired; returns (blocks, outputs, None, the torque)."""
    builder, scenario, spec, reference = stage.builder, stage.scenario, stage.spec, stage.reference
    plant, arm, controller_plant = stage.plant, stage.arm, stage.controller_plant
    control, transform = scenario.control, scenario.transform()
    add = builder.AddNamedSystem
    eta = add(
        "eta",
        FeedforwardTimeScaling(
            transform,
            control.vmax,
            enabled=spec.eta,
            period=control.period,
            feedback_clock=spec.governed,
        ),
    )
    psi = add("psi", CoordinateTransform(transform, plant.num_positions(arm)))
    feedback = add("feedback_time_scaling", _feedback_system(scenario, spec))
    pd = add(
        "pd",
        PdController(
            control.kp,
            control.kd,
            acceleration_feedforward=spec.governed,
            num_joints=scenario.num_joints,
            wraps=transform.wraps,
        ),
    )
    model = controller_model_context(controller_plant, control.model_scale)
    torque = add("linearizing_torque", LinearizingTorque(controller_plant, model_context=model))
    connect, measured = builder.Connect, stage.state.get_output_port()
    connect(eta.GetOutputPort("tau"), reference.GetInputPort("tau"))
    connect(reference.GetOutputPort("reference"), eta.GetInputPort("reference"))
    connect(measured, psi.GetInputPort("state"))
    connect(measured, torque.GetInputPort("estimated_state"))
    connect(psi.GetOutputPort("x_state"), feedback.GetInputPort("x_state"))
    connect(psi.GetOutputPort("x_state"), pd.GetInputPort("x_state"))
    connect(eta.GetOutputPort("desired_state"), pd.GetInputPort("desired_state"))
    connect(feedback.GetOutputPort("s_feedback"), pd.GetInputPort("s_feedback"))
    connect(pd.GetOutputPort("v"), torque.GetInputPort("v"))
    connect(feedback.GetOutputPort("feedback_terms"), torque.GetInputPort("feedback_terms"))
    connect(psi.GetOutputPort("linearization"), torque.GetInputPort("linearization"))
    if spec.governed:
        connect(psi.GetOutputPort("linearization"), feedback.GetInputPort("linearization"))
        connect(feedback.GetOutputPort("s_feedback"), eta.GetInputPort("s_feedback"))
        connect(eta.GetOutputPort("desired_acceleration"), pd.GetInputPort("desired_acceleration"))
    blocks = dict(
        eta=eta, psi=psi, feedback_time_scaling=feedback, pd=pd, linearizing_torque=torque
    )
    outputs = {name: eta.GetOutputPort(name) for name in ("desired_state", "s", "tau", "theta_d")}
    outputs |= {
        "x_state": psi.GetOutputPort("x_state"),
        "s_feedback": feedback.GetOutputPort("s_feedback"),
    }
    return blocks, outputs, None, torque.GetOutputPort("actuation")


def _add_diffik(stage: _Stage):
    """Drake's differential IK (swerve.systems.diffik) on the scenario's own
    scene, its commanded velocity integrated into a joint reference that the
    tracking baseline follows; returns (blocks, outputs, geometry_query, the torque)."""
    from pydrake.planning import RobotDiagramBuilder

    from swerve.diagrams.scene import populate_scene
    from swerve.systems.baselines import D0, D_SAFE
    from swerve.systems.diffik import TipGoal, VelocityIntegrator, make_diffik

    builder, scenario, reference = stage.builder, stage.scenario, stage.reference
    planning = RobotDiagramBuilder(time_step=0.0)
    model_arm = populate_scene(
        planning.plant(), planning.scene_graph(), scenario, simulated=False
    ).arm
    robot = planning.Build()
    # The one rule: the CBF's clearance d_safe, the potential field's influence d0.
    diffik, tip = make_diffik(robot, model_arm, scenario.control.vmax, D_SAFE, D0)
    diffik = builder.AddNamedSystem("diffik", diffik)
    goal = builder.AddNamedSystem("tip_goal", TipGoal(robot.plant(), tip))
    integrator = builder.AddNamedSystem(
        "velocity_integrator", VelocityIntegrator(scenario.theta_initial())
    )
    connect = builder.Connect
    connect(reference.GetOutputPort("theta_r"), goal.GetInputPort("theta_r"))
    connect(reference.GetOutputPort("theta_r"), diffik.get_input_port_nominal_posture())
    connect(
        goal.GetOutputPort("desired_cartesian_poses"),
        diffik.get_input_port_desired_cartesian_poses(),
    )
    connect(integrator.GetOutputPort("position"), diffik.get_input_port_position())
    connect(
        diffik.get_output_port_commanded_velocity(), integrator.GetInputPort("commanded_velocity")
    )
    blocks, outputs, query, actuation = _add_baseline(
        stage, reference_state=integrator.GetOutputPort("reference_state")
    )
    blocks |= {"diffik": diffik, "tip_goal": goal, "velocity_integrator": integrator}
    outputs |= {"diffik_reference": integrator.GetOutputPort("reference_state")}
    return blocks, outputs, query, actuation


def _add_baseline(stage: _Stage, reference_state=None):
    """A baseline: theta_r on a plain clock (tau = t) into its
    BaselineController (or, given ``reference_state``, that joint reference);
    returns (blocks, outputs, its geometry_query input, the torque)."""
    builder, scenario, reference = stage.builder, stage.scenario, stage.reference
    plant, scene_graph, controller_plant = stage.plant, stage.scene_graph, stage.controller_plant
    inspector = scene_graph.model_inspector()
    arm_indices = set(plant.GetBodyIndices(stage.arm))
    arm_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(stage.arm)]
    arm_geometries = [g for b in arm_bodies for g in plant.GetCollisionGeometriesForBody(b)]
    others = [
        plant.get_body(BodyIndex(i))
        for i in range(plant.num_bodies())
        if BodyIndex(i) not in arm_indices
    ]
    obstacle_geometries = [g for b in others for g in plant.GetCollisionGeometriesForBody(b)]
    # The controller plant's body and the geometry's pose in it, for each arm
    # geometry: the witness point's Jacobian comes from there.
    frames = {}
    for b in arm_bodies:
        frame = controller_plant.GetBodyByName(b.name()).body_frame()
        for g in plant.GetCollisionGeometriesForBody(b):
            frames[g] = (frame, inspector.GetPoseInFrame(g))
    controller = builder.AddNamedSystem(
        "controller",
        BaselineController(
            stage.spec.baseline,
            controller_plant,
            [(a, o) for a in arm_geometries for o in obstacle_geometries],
            frames,
            {g: inspector.GetShape(g).Clone() for g in arm_geometries + obstacle_geometries},
            *check_gains(scenario.control.kp, scenario.control.kd, scenario.num_joints),
            scenario.control.vmax,
        ),
    )
    clock = builder.AddNamedSystem("clock", Clock())
    builder.Connect(clock.GetOutputPort("tau"), reference.GetInputPort("tau"))
    builder.Connect(stage.state.get_output_port(), controller.GetInputPort("estimated_state"))
    if reference_state is None:
        reference_state = reference.GetOutputPort("theta_r_state")
    builder.Connect(reference_state, controller.GetInputPort("reference_state"))
    outputs = {"slack": controller.GetOutputPort("slack")}
    return (
        {"clock": clock, "controller": controller},
        outputs,
        controller.GetInputPort("geometry_query"),
        controller.GetOutputPort("actuation"),
    )
