"""Random problems for an arm of any number of joints (``swerve bench`` and
``swerve scenes`` with ``--arm`` or ``--scenario``), seeded.

A problem (docs/n_joints.md reads the results):

- a pose theta_s drawn in the arm's problem space (ARMS: the joints' box, or a
  narrower one where the arm's obstacles are meant to meet a stretched arm),
  and a sphere of radius in the arm's range centred on a point of the arm at
  that pose (the tip, or a named body's origin): so the arm reaches it;
- its region fitted from the geometry (swerve.diagrams.joint_fit, as
  ``[region] fit = true`` fits it); a sphere whose region has no k > 1 with
  room to squeeze is drawn again, and counted as refused;
- a reference through theta_s: start theta_s - d and goal theta_s + d, with d
  drawn so that both lie outside S2 by 10 % and inside the joints' limits,
  the arm clear at both, held 1 s then moved at a speed drawn in SPEED times
  V_max (V_max drawn in VMAX); the run lasts until the slowest traversal
  within V_max has had time to finish, plus 3 s;
- every check a run passes (coverage bound, S2 in the box, joint limits).

The problem is written as a scenario file with its region given (theta0, L,
k), so ``swerve simulate --scenario`` reruns it without fitting again.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from swerve.diagrams.scenario import Arm, Control, Obstacle, Reference, Scenario
from swerve.systems.checks import ScenarioError

VMAX = (1.0, 3.0)
"""rad/s: V_max, uniform."""

SPEED = (0.5, 1.0)
"""The undeformed reference's joint rate, as a fraction of V_max, uniform."""

MAX_DRAWS = 40
"""Draws of one problem's sphere and reference before giving up on the index."""


@dataclasses.dataclass(frozen=True)
class ProblemSpace:
    """Where an arm's random problems are drawn.

    Attributes:
        arm: the arm.
        low, high: the box theta_s is drawn in, rad (None: the joints' box).
        body: the body whose origin the sphere is centred on; None: the tip.
        radius: the sphere's radius range, m.
        half_move: the range of |d_j| of the reference, rad.
        along_links: the sphere is centred on a point drawn anywhere along
            the arm's links instead (body is then not used): a uniform point
            of the axes of the moving links' collision capsules and
            cylinders (link_axes).
        fit: region.fit of the problems' regions (true: the fit the arm
            takes, PLACEMENTS).
        placement: where the obstacles go (PLACEMENTS).
    """

    arm: Arm
    low: tuple | None = None
    high: tuple | None = None
    body: str | None = None
    radius: tuple = (0.03, 0.06)
    half_move: tuple = (0.3, 1.2)
    along_links: bool = False
    fit: bool | str = True
    placement: str = "on_arm"


PLACEMENTS = {
    "on_arm": "spheres centred on the arm at drawn poses, a reference through the first "
    "one's pose (draw_arm_problem): any arm",
    "ring": "cylinders in a ring about the base, beyond the first link's reach, and a "
    "reference across an S1 (swerve.analysis.scenes.random_scene): the paper's planar arm",
}
"""How a problem space places its obstacles."""

PAPER_SPACE = ProblemSpace(Arm(), placement="ring")
"""The paper's arm: the scenes of docs/several_obstacles.md and the bench's."""


PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_HOME = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)

ARMS = {
    "three_link": ProblemSpace(
        Arm(urdf="package://swerve/three_link_arm.urdf"),
        low=(-math.pi, -0.4, -0.4),
        high=(math.pi, 0.4, 0.4),
    ),
    "spatial_arm": ProblemSpace(
        Arm(urdf="package://swerve/spatial_arm.urdf"),
        low=(-2.0, -0.8, -0.4),
        high=(2.0, 1.0, 0.4),
    ),
    "panda": ProblemSpace(
        Arm(
            urdf="package://example-robot-data/robots/panda_description/urdf/panda_collision.urdf",
            joints=PANDA_JOINTS,
        ),
        low=tuple(q - 0.3 for q in PANDA_HOME),
        high=tuple(q + 0.3 for q in PANDA_HOME),
        body="panda_link5",
        radius=(0.04, 0.08),
        half_move=(0.3, 0.8),
        fit="plane",  # the box fit's ellipsoid fills the Panda's box (docs/n_joints.md)
    ),
}
for _name in ("three_link", "spatial_arm", "panda"):
    ARMS[f"{_name}_links"] = dataclasses.replace(ARMS[_name], along_links=True)
"""The arms Swerve ships with their problem spaces (``--arm NAME``): the
3-link planar arm and the 3-joint spatial arm with spheres at the tip of a
stretched arm, and the Panda (the robots extra) with a sphere on its forearm
(panda_link5) near its home pose; and NAME_links, each arm's box with the
sphere centred anywhere along its links (where obstacles are in practice)."""


def space_of(scenario: Scenario) -> ProblemSpace:
    """The problem space of a scenario's arm: the shipped arm's, or the
    joints' box and the tip for another."""
    for space in (PAPER_SPACE, *ARMS.values()):
        if space.arm == scenario.arm:
            return space
        if space.arm.urdf == scenario.arm.urdf and space.arm.joints == scenario.arm.joints:
            return dataclasses.replace(space, arm=scenario.arm)  # its welds, base, radius
    return ProblemSpace(scenario.arm)


def _base(space: ProblemSpace, theta) -> Scenario:
    from swerve.systems.ellipsoid import nowhere

    n = len(theta)
    return Scenario(
        arm=space.arm,
        obstacles=(Obstacle(shape="sphere", center=(9.0, 9.0, 9.0), radius=0.01),),
        regions=(nowhere(n),),
        control=Control(variant="governed"),
        reference=Reference(times=(0.0,), waypoints=(tuple(theta),)),
    )


def _sphere(space: ProblemSpace, theta, rng) -> Obstacle:
    """A sphere centred on the arm at theta (the tip, the body's origin, or
    a point anywhere along its links)."""
    from swerve.diagrams.planning import planning
    from swerve.urdf import TIP_FRAME

    model = planning(_base(space, theta))
    plant = model.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(theta, dtype=float))
    if space.along_links:
        p = point_along_links(link_axes(model, context), rng.uniform())
    else:
        frame = plant.GetFrameByName(space.body or TIP_FRAME, model.arm)
        p = frame.CalcPoseInWorld(context).translation()
    radius = round(float(rng.uniform(*space.radius)), 4)
    return Obstacle(shape="sphere", center=tuple(round(float(v), 4) for v in p), radius=radius)


def link_axes(model, context) -> np.ndarray:
    """The axes (segments, K x 2 x 3, world frame at ``context``) of the
    collision capsules and cylinders of the arm's moving links, a sphere's
    centre as a segment of no length: where a point "along the links" lies.
    Links that no driven joint moves (a fixed column) are left out."""
    from pydrake.geometry import Capsule, Cylinder, Sphere

    plant, inspector = model.plant, model.scene_graph.model_inspector()
    out = []
    for g in model.arm_geometries:
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(g))
        if not model.ancestors.get(int(body.index())):
            continue
        shape = inspector.GetShape(g)
        X_WG = plant.EvalBodyPoseInWorld(context, body) @ inspector.GetPoseInFrame(g)
        if isinstance(shape, (Capsule, Cylinder)):
            half = 0.5 * shape.length()
            out.append([X_WG @ np.array([0.0, 0.0, z]) for z in (-half, half)])
        elif isinstance(shape, Sphere):
            out.append([X_WG.translation()] * 2)
    return np.asarray(out, dtype=float).reshape(-1, 2, 3)


def point_along_links(segments, t: float) -> np.ndarray:
    """The point a share ``t`` in [0, 1] of the way along the segments (K x 2
    x 3) laid end to end: uniform in length over them, a segment of no length
    (a sphere's centre) given the weight of 1 cm."""
    segments = np.asarray(segments, dtype=float)
    lengths = np.maximum(np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1), 0.01)
    ends = np.cumsum(lengths)
    s = float(t) * ends[-1]
    i = int(min(np.searchsorted(ends, s), len(lengths) - 1))
    share = min(1.0, max(0.0, (s - (ends[i] - lengths[i])) / lengths[i]))
    return segments[i, 0] + share * (segments[i, 1] - segments[i, 0])


def _box(space: ProblemSpace, n: int, scenario: Scenario):
    """(low, high) of theta_s's box and the model's (lower, upper) limits."""
    from swerve.diagrams.planning import planning

    model = planning(scenario)
    low = model.lower if space.low is None else np.maximum(space.low, model.lower)
    high = model.upper if space.high is None else np.minimum(space.high, model.upper)
    return low, high, model.limits


def draw_arm_problem(
    index: int,
    seed: int,
    space: ProblemSpace,
    n: int,
    draws: list | None = None,
    obstacles: int = 1,
    fits: int | None = None,
) -> dict | None:
    """The problem's scenario dict, or None when MAX_DRAWS draws found none
    (deterministic per index and seed). ``draws``, when given, collects why
    each refused draw was refused. With several ``obstacles``, each is a
    sphere on the arm at a pose of its own; the reference passes the first
    one's. ``fits``: the most draws that may reach the fit (None: any)."""
    from swerve.diagrams.fitting import fit_regions

    rng = np.random.default_rng([seed, index])
    low, high, limits = _box(space, n, _base(space, np.zeros(n)))
    fitted = 0
    for _ in range(MAX_DRAWS):
        if fits is not None and fitted >= fits:
            break
        theta_s = rng.uniform(low, high)
        spheres = [_sphere(space, theta_s, rng)]
        spheres += [_sphere(space, rng.uniform(low, high), rng) for _ in range(obstacles - 1)]
        d = rng.uniform(*space.half_move, size=len(theta_s)) * rng.choice([-1.0, 1.0], len(theta_s))
        start, goal = theta_s - d, theta_s + d
        outside = np.any(np.minimum(start, goal) < limits[0]) or np.any(
            np.maximum(start, goal) > limits[1]
        )
        if outside:
            _refused(draws, "reference.waypoints: the reference leaves the joints' limits")
            continue
        scenario = _problem(space, spheres, start, goal, rng)
        try:
            _check_ends_clear(scenario, space)
            fitted += 1
            problem = _with_regions(scenario, fit_regions(scenario, mode=space.fit))
        except ScenarioError as err:
            _refused(draws, str(err))
            continue
        return _problem_dict(problem)
    return None


def _check_ends_clear(scenario: Scenario, space: ProblemSpace) -> None:
    """The start and the goal clear of every obstacle, by the plane fit's
    margin where the space's fit is the plane fit (what the fit checks
    first), without fitting."""
    from swerve.diagrams.plane_checks import plane_margin
    from swerve.diagrams.plane_fit import check_waypoints_clear
    from swerve.diagrams.planning import collisions

    if space.fit == "plane":  # the margin's check holds the plain one
        check_waypoints_clear(scenario, plane_margin(scenario))
        return

    ends = np.array([scenario.reference.waypoints[0], scenario.reference.waypoints[-1]])
    hits = collisions(scenario)(ends)[0]
    for hit, key, what in zip(
        hits,
        ("initial.theta", "reference.waypoints"),
        ("initial state", "final waypoint"),
        strict=True,
    ):
        if hit:
            raise ScenarioError(key, "...", f"the {what} collides with an obstacle")


def _refused(draws, why: str) -> None:
    if draws is not None:
        draws.append(why)


def _problem(space: ProblemSpace, spheres, start, goal, rng) -> Scenario:
    """The provisional problem: the spheres, the reference, V_max; a region
    far away (the fit gives the real ones)."""
    from swerve.systems.ellipsoid import nowhere

    vmax = round(float(rng.uniform(*VMAX)), 3)
    speed = float(rng.uniform(*SPEED)) * vmax
    move = float(np.abs(goal - start).max()) / speed
    start, goal = (tuple(round(float(v), 4) for v in p) for p in (start, goal))
    return Scenario(
        arm=space.arm,
        obstacles=tuple(spheres),
        regions=(nowhere(len(start)),),
        control=Control(variant="governed", vmax=vmax),
        reference=Reference(times=(0.0, 1.0, round(1.0 + move, 3)), waypoints=(start, start, goal)),
    )


def _with_regions(scenario: Scenario, fits) -> Scenario:
    """The problem with its fitted regions, checked as a run checks it (the
    start and goal outside S2 by the fit's own rule, the arm clear at both,
    the segment through an S1, the coverage bound, the joint limits)."""
    from swerve.analysis.sweep import reference_scenario
    from swerve.diagrams.box_coverage import forget_coverage
    from swerve.diagrams.fitting import check_regions

    ends = (
        np.asarray(scenario.reference.waypoints[0]),
        np.asarray(scenario.reference.waypoints[-1]),
    )
    regions = tuple(f.region for f in fits)
    segment = ends[0] + np.outer(np.linspace(0.0, 1.0, 201), ends[1] - ends[0])
    if not any(min(float(r.rho(p)) for p in segment) < 0.9 for r in regions):
        raise ScenarioError("reference.waypoints", "...", "the reference misses every S1")
    problem = reference_scenario(scenario.replace(regions=regions), scenario.control.vmax)
    # Checked on the very sample a run of the problem file draws (a new
    # process has no fit whose check sample it could reuse).
    forget_coverage(problem)
    check_regions(problem)
    return problem


def arm_table(arm: Arm) -> dict:
    """The [arm] table of a scenario file: every key that is set."""
    table = {"urdf": arm.urdf}
    for name in ("link_radius", "joints", "welded", "base"):
        value = getattr(arm, name)
        if value is not None:
            table[name] = dict(value) if name == "welded" else value
    return table


def arm_of_file(path) -> Scenario:
    """The base scenario of a scenario file's arm alone (its [arm] table; the
    rest of the file is not read): for drawing random problems for it."""
    from pathlib import Path

    from swerve.diagrams.arm_model import load_model
    from swerve.diagrams.scenario_file import read_toml, resolve_urdf

    table = read_toml(path).get("arm", {})
    if not isinstance(table, dict):
        raise ScenarioError("arm", table, "must be a table ([arm] with its keys)")
    table = dict(table)
    if "urdf" in table:
        table["urdf"] = resolve_urdf(table["urdf"], Path(path).parent)
    arm = Arm(**table)
    return _base(ProblemSpace(arm), np.zeros(load_model(arm).plant.num_positions()))


def _problem_dict(scenario: Scenario) -> dict:
    """A scenario file's content for a problem, its regions given."""
    return {
        "duration": scenario.duration,
        "arm": arm_table(scenario.arm),
        "obstacles": [
            {"shape": o.shape, "center": list(o.center), "radius": o.radius}
            for o in scenario.obstacles
        ],
        "regions": [r.table() for r in scenario.regions],
        "control": {"variant": "governed", "vmax": scenario.control.vmax},
        "reference": {
            "times": list(scenario.reference.times),
            "waypoints": [list(w) for w in scenario.reference.waypoints],
        },
    }


def arm_scenario(name: str) -> Scenario:
    """The base scenario of a shipped arm (``--arm NAME``): the arm, its joints."""
    from swerve.diagrams.scenario import PAPER

    if name == "two_link":
        return PAPER
    space = ARMS[name]
    return _base(space, np.zeros(len(space.low)))


ARM_NAMES = ("two_link", *ARMS)
"""The names ``--arm`` takes: the paper's arm and ARMS."""
