"""The check every run of a plane region passes (docs/reading.md, section 12),
and the measurements the plane fit shares with it: the deformed reference
D^-1(theta_r) clears every obstacle by the margin at dense samples
(SceneGraph), and every colliding cell of each region's plane inside S2 lies
inside S1.

A plane region's guarantee is for references in its plane; the arm's
tracking error leaves the plane by a little, so poses nearer the obstacles
than the margin count as colliding, and the deformed path itself is checked
before the run.
"""

from __future__ import annotations

import math

import numpy as np

from swerve.diagrams.planning import LIMIT_SAMPLES_PER_S, arm_obstacle_pairs, collisions
from swerve.diagrams.scenario import Scenario
from swerve.systems import plane
from swerve.systems.checks import ScenarioError
from swerve.systems.composition import Transform

PLANE_CELL = 0.05
"""The plane grid's cell, rad."""


PLANE_MARGIN = 0.01
"""The least clearance (m) a plane region's deformed reference must keep, and
what the plane's grid counts as colliding (region.margin when larger): the
arm's tracking error leaves the plane by a little."""


def plane_margin(scenario: Scenario) -> float:
    """The margin of a scenario's plane regions: region.margin, at least PLANE_MARGIN."""
    return max(PLANE_MARGIN, scenario.fit.margin)


def clearances(scenario: Scenario, obstacle: int | None = None, reach: float = 1.0):
    """The clearance oracle: poses (N x n) -> the least signed distance (m)
    from the arm to the obstacles (to ``obstacle`` alone, when given), capped
    at ``reach``."""
    pairs = arm_obstacle_pairs(scenario, obstacle)

    def measure(poses):
        q = np.asarray(poses, dtype=float)
        return np.array([min((d for d, _ in pairs(p, reach)), default=reach) for p in q])

    return measure


def dense_times(scenario: Scenario) -> np.ndarray:
    path = scenario.path()
    span = path.end_time - path.times[0]
    return np.linspace(path.times[0], path.end_time, max(2, int(LIMIT_SAMPLES_PER_S * span)))


def deformed_clearance(
    scenario: Scenario, regions, margin: float, *, everywhere: bool = True
) -> tuple[float, float]:
    """(least clearance, its time) of the deformed reference D^-1(theta_r) to
    every obstacle, at dense samples: all of them (the reference outside
    every S2 is followed as it is, and must be clear too), or with
    ``everywhere`` false only where some region deforms it. A pose the
    reference holds is measured once."""
    path = scenario.path()
    transform = Transform(regions, "identity")
    times, poses = [], []
    for t in dense_times(scenario):
        theta_r = np.asarray(path.value(t), dtype=float)
        deformed = any(r.rho(theta_r) < r.k for r in regions)
        if not (deformed or everywhere):
            continue
        pose = transform.inverse(theta_r) if deformed else theta_r
        if poses and np.array_equal(pose, poses[-1]):
            continue
        times.append(t)
        poses.append(pose)
    if not poses:
        return math.inf, math.nan
    # The least clearance only: measured within a near reach first (few of the
    # arm's geometries are that near, so few pairs to read), the far one only
    # where no pose comes that near. The least and its time are the same.
    poses = np.asarray(poses)
    near, far = max(NEAR_REACH, 2 * margin), max(1.0, 10 * margin)
    d = clearances(scenario, reach=near)(poses)
    if not d.min() < near:
        d = clearances(scenario, reach=far)(poses)
    i = int(np.argmin(d))
    return float(d[i]), float(times[i])


NEAR_REACH = 0.1
"""m: the reach of deformed_clearance's first measurement."""


CHECK_CELLS_PER_AXIS = 5
"""The run's plane check: cells per smallest semi-axis of S1 (at most PLANE_CELL)."""


CHECK_HALF_CELLS_MAX = 200
"""The run's plane check: at most this many cells from theta0 to S2's edge
along its longest axis (a long thin S1 is checked on coarser cells, the
deformed reference's clearance on its dense samples still)."""


def check_plane_regions(scenario: Scenario) -> float | None:
    """The checks every run of a plane region passes, beside the start and
    the goal outside S2 and the S2 apart (swerve.diagrams.joint_fit): the
    deformed reference clears every obstacle by the margin, and every
    colliding cell of each region's plane inside S2 lies inside S1 (its joint
    limits are check_joint_limits'). Returns the deformed reference's least
    clearance, m (None without plane regions). Raises ScenarioError saying
    what failed, by how much, and what to change."""
    regions = [r for r in scenario.regions if plane.is_plane_region(r)]
    if not regions:
        return None
    margin = plane_margin(scenario)
    several = len(scenario.regions) > 1
    clearance, t = deformed_clearance(scenario, list(scenario.regions), margin)
    if clearance < margin:
        raise ScenarioError(
            "regions" if several else "region",
            f"clearance {1000 * clearance:.1f} mm at t = {t:.3f} s",
            f"the deformed reference psi^-1(x_r) keeps a clearance of {1000 * clearance:.1f} mm "
            f"from an obstacle at t = {t:.3f} s, where a plane region needs {1000 * margin:g} mm "
            "(the larger of region.margin and 10 mm): the region does not hold the obstacle's "
            'cells in its plane; set [region] fit = "plane" to fit it, or move the reference',
        )
    oracle = collisions(scenario, margin)
    for i, region in enumerate(scenario.regions):
        if region in regions:
            _check_plane_cells(region, oracle, margin, f"regions[{i}]" if several else "region")
    return clearance


def _check_plane_cells(region, oracle, margin: float, key: str) -> None:
    """Every cell of the region's plane within S2 that collides (within the
    margin) lies inside S1."""
    basis = plane.plane_basis(region)
    semi = 1.0 / np.linalg.svd(region.matrix, compute_uv=False)
    h = min(PLANE_CELL, semi.min() / CHECK_CELLS_PER_AXIS)
    h = max(h, region.k * semi.max() / CHECK_HALF_CELLS_MAX)  # a long thin S1
    half = int(math.ceil(region.k * semi.max() / h)) + 1
    grid = plane.PlaneGrid(np.asarray(region.theta0), basis[:, 0], basis[:, 1], h, 2 * half + 1)
    i = np.arange(grid.cells)
    cells = np.stack(np.meshgrid(i, i, indexing="ij"), axis=-1).reshape(-1, 2)
    poses = grid.poses(cells)
    rho = plane.rho_of_points(region, poses)
    in_s2 = (rho < region.k) & (rho > 1.0)
    if not in_s2.any():
        return
    hits = oracle(poses[in_s2])[0]
    if hits.any():
        worst, least = float(rho[in_s2][hits].max()), float(rho[in_s2][hits].min())
        theta = np.round(poses[in_s2][hits][np.argmax(rho[in_s2][hits])], 3).tolist()
        raise ScenarioError(
            key,
            f"a colliding pose at rho = {worst:.3f}",
            f"the pose {theta} of the region's plane collides (within {1000 * margin:g} mm) "
            f"inside S2 but outside S1 (rho = {worst:.3f} > 1; {int(hits.sum())} of "
            f"{int(in_s2.sum())} cells of {h:.3f} rad between S1 and S2): the squeeze would take "
            f"the arm there; enlarge S1 past rho = {worst:.3f}, lower k below {least:.3f}, or "
            'set [region] fit = "plane"',
        )
