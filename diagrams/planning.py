"""The arm and its obstacles as a planning model: the oracles the box and
plane fits sample (SceneGraph's signed distances at a pose, a collision mask
over poses), the arm's position limits, and the check that the deformed
reference stays inside them (docs/reading.md, section 11).

The paper's arm has no position limits; a URDF arm's are read off the
controller's model. The box's Sobol sample, the plane's grid and the checks
before a run use these, so that what those fits certify and what a run checks
are measured the same way (the torus grid of two joints is measured with the
diagram's own clearance monitor: swerve.diagrams.torus_grid).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from swerve.diagrams.scenario import Scenario
from swerve.systems import sampled_fit
from swerve.systems.checks import ScenarioError

LIMIT_TOLERANCE = 1e-9
"""How far past a position limit (rad) the deformed reference may go."""


@dataclasses.dataclass(frozen=True)
class Planning:
    """The scenario's arm and obstacles in a planning model, for posing."""

    diagram: object
    plant: object
    scene_graph: object
    arm: object
    arm_geometries: list
    obstacle_geometries: list
    lower: np.ndarray  # the joints' box
    upper: np.ndarray
    limits: tuple  # the model's position limits (lower, upper), +-inf where none
    ancestors: dict  # body index -> the driven joints (coordinates) that move it


def geometry_key(scenario: Scenario) -> tuple:
    return (
        scenario.arm.key(),
        tuple(o.key() for o in scenario.obstacles),
        tuple(map(tuple, scenario.reference.waypoints)),
    )


_PLANNING: dict = {}


def planning(scenario: Scenario) -> Planning:
    """The planning model of the scenario's geometry (cached per geometry)."""
    key = geometry_key(scenario)
    if key in _PLANNING:
        return _PLANNING[key]
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from swerve.diagrams.scene import populate_scene

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    scene = populate_scene(plant, scene_graph, scenario, simulated=False)
    diagram = builder.Build()
    lower = plant.GetPositionLowerLimits()
    upper = plant.GetPositionUpperLimits()
    limits = position_limits(scenario)
    centre = np.asarray(scenario.reference.waypoints, dtype=float)
    centre = 0.5 * (centre.min(axis=0) + centre.max(axis=0))
    box = sampled_fit.joint_box(lower, upper, centre=centre)
    ancestors = _ancestors(plant, scene.arm)
    if len(_PLANNING) >= 8:
        _PLANNING.clear()
    _PLANNING[key] = Planning(
        diagram, plant, scene_graph, scene.arm, scene.arm_geometries,
        scene.obstacle_geometries, box[0], box[1], limits, ancestors,
    )  # fmt: skip
    return _PLANNING[key]


def _ancestors(plant, arm) -> dict:
    """body index -> the set of position coordinates whose joints move it."""
    out = {int(b): set() for b in plant.GetBodyIndices(arm)}
    for index in plant.GetJointIndices(arm):
        joint = plant.get_joint(index)
        if joint.num_positions() == 0:
            continue
        for body in plant.GetBodiesKinematicallyAffectedBy([index]):
            if int(body) in out:
                out[int(body)].add(joint.position_start())
    return out


def arm_obstacle_pairs(scenario: Scenario, obstacle: int | None = None):
    """pairs(q, reach): the (signed distance, arm body index) of each arm
    geometry within ``reach`` of an obstacle (of ``obstacle`` alone, when
    given) at the pose q, measured with the planning model's SceneGraph."""
    model = planning(scenario)
    plant = model.plant
    context = model.diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    sg_context = model.scene_graph.GetMyContextFromRoot(context)
    inspector = model.scene_graph.model_inspector()
    port = model.scene_graph.get_query_output_port()
    obstacles = model.obstacle_geometries
    if obstacle is not None:
        obstacles = list(plant.GetCollisionGeometriesForBody(_obstacle_body(model, obstacle)))
    wanted = set(obstacles)
    body_of = {
        g: int(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index())
        for g in model.arm_geometries
    }

    def pairs(q, reach: float):
        plant.SetPositions(plant_context, q)
        for pair in port.Eval(sg_context).ComputeSignedDistancePairwiseClosestPoints(reach):
            a, b = pair.id_A, pair.id_B
            if a in body_of and b in wanted:
                yield pair.distance, body_of[a]
            elif b in body_of and a in wanted:
                yield pair.distance, body_of[b]

    return pairs


def collisions(scenario: Scenario, margin: float = 0.0, obstacle: int | None = None):
    """The collision oracle of the scenario's geometry: poses (N x n) ->
    (colliding mask, the set of touching arm bodies per colliding pose). A
    pose collides where an arm geometry is within ``margin`` of an obstacle
    (of ``obstacle`` alone, when given)."""
    pairs = arm_obstacle_pairs(scenario, obstacle)

    def collides(poses):
        mask, touching = np.zeros(len(poses), dtype=bool), []
        for i, q in enumerate(np.asarray(poses, dtype=float)):
            hits = {body for distance, body in pairs(q, margin) if distance <= margin}
            if hits:
                mask[i] = True
                touching.append(hits)
        return mask, touching

    return collides


def _obstacle_body(model: Planning, index: int):
    from pydrake.multibody.tree import ModelInstanceIndex

    names = ["obstacle"] + [f"obstacle_{i}" for i in range(1, 64)]
    instance = model.plant.GetModelInstanceByName(names[index])
    assert isinstance(instance, ModelInstanceIndex)
    return model.plant.GetBodyByName("obstacle", instance)


LIMIT_SAMPLES_PER_S = 2000
"""Poses per second of reference on which check_joint_limits evaluates D^-1."""


_LIMITS: dict = {}


def position_limits(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The arm's position limits (lower, upper), +-inf where it has none
    (cached per arm; read off the controller's model, without a scene)."""
    key = scenario.arm.key()
    if key not in _LIMITS:
        from swerve.diagrams.scene import make_controller_plant

        plant = make_controller_plant(scenario)
        lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        big = sampled_fit.UNBOUNDED_LIMIT
        _LIMITS[key] = (
            np.where(np.abs(lower) > big, -np.inf, lower),
            np.where(np.abs(upper) > big, np.inf, upper),
        )
    return _LIMITS[key]


def check_joint_limits(scenario: Scenario) -> None:
    """Refuses a deformed reference D^-1(theta_r) that leaves the model's
    position limits, naming the joint, the time and by how much (the paper
    has no position limits; docs/reading.md, section 11)."""
    lower, upper = position_limits(scenario)
    if not (np.isfinite(lower).any() or np.isfinite(upper).any()):
        return  # an arm without position limits (the paper's)
    _check_start_within_limits(scenario, lower, upper)
    transform = scenario.transform()
    path = scenario.path()
    end = path.end_time
    times = np.linspace(
        path.times[0], end, max(2, int(LIMIT_SAMPLES_PER_S * (end - path.times[0])))
    )
    for t in times:
        theta = deformed(transform, path.value(t))
        over = np.maximum(theta - upper, lower - theta)
        j = int(np.argmax(over))
        if over[j] > LIMIT_TOLERANCE:
            side = "upper" if theta[j] > upper[j] else "lower"
            limit = upper[j] if side == "upper" else lower[j]
            raise ScenarioError(
                "reference.waypoints",
                f"joint {j + 1} at t = {t:.3f} s",
                f"the deformed reference psi^-1(x_r) = {np.round(theta, 3).tolist()} passes "
                f"joint {j + 1}'s {side} limit {limit:.4f} rad by {over[j]:.4f} rad: the arm "
                "would have to leave its range to go around the obstacle; move the reference "
                "or the obstacle, or lower k",
            )


def _check_start_within_limits(scenario: Scenario, lower, upper) -> None:
    """Refuses an initial state past a joint's position limit, naming the joint."""
    from swerve.diagrams.arm_model import load_model

    theta = scenario.theta_initial()
    over = np.maximum(theta - upper, lower - theta)
    j = int(np.argmax(over))
    if over[j] <= LIMIT_TOLERANCE:
        return
    model = load_model(scenario.arm)
    movable = [model.plant.get_joint(i) for i in model.plant.GetJointIndices(model.arm)]
    names = [joint.name() for joint in movable if joint.num_positions() > 0]
    side, limit = ("upper", upper[j]) if theta[j] > upper[j] else ("lower", lower[j])
    raise ScenarioError(
        "initial.theta",
        np.round(theta, 4).tolist(),
        f"joint {j + 1} ({names[j] if j < len(names) else '?'}) starts at {theta[j]:.4f} rad, "
        f"past its {side} position limit {limit:.4f} rad: start within the joint's range",
    )


def deformed(transform, theta_r) -> np.ndarray:
    """psi^-1(P(theta_r)): the pose the arm is asked to follow."""
    theta_r = np.asarray(theta_r, dtype=float).tolist()
    x = transform.output_terms(*theta_r, *(0.0,) * len(theta_r))
    return transform.inverse(x[: len(theta_r)])


def limit_violation(plant, theta: np.ndarray) -> float:
    """The most any joint of the traces ``theta`` (N x n) goes past the
    plant's position limits, rad (0 within them)."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    if not len(theta):
        return 0.0
    over = np.maximum(theta - upper, lower - theta)
    return float(max(0.0, over.max()))
