"""The region fitted from the scenario's own geometry (SPEC section 8).

The arm is posed on an N x N grid over the joint-space torus and measured with
the diagram's own SceneGraph query (ClearanceMonitor's); the math of the fit
is in swerve.systems.fit. The grid is cached per geometry, in memory and on
disk (``$XDG_CACHE_HOME/swerve``, or ``~/.cache/swerve``), so a repeated run
does not pay for it again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
from pathlib import Path

import numpy as np

from swerve.diagrams.scenario import Scenario
from swerve.systems import fit
from swerve.systems.checks import ScenarioError
from swerve.systems.region import JointSpaceRegion

DEFAULT_GRID = 400
COVERAGE_MIN = 0.99
"""The share of colliding configurations S1 must cover (SPEC section 8; the
paper's hand fit covers 99.6 %)."""

_GRIDS: dict = {}

GRID_CACHE_VERSION = 1
"""Part of every cached grid's key: raise it when the clearance or the grid's
layout changes, so no grid measured by older code is read back."""

# A region far from anything, so that a scenario can be built for its geometry
# before its own region is known.
_NOWHERE = JointSpaceRegion(theta0=(90.0, 90.0), a=0.01, b=0.01, phi0=0.0, k=2.0)


def _geometry_key(scenario: Scenario, n: int) -> str:
    url = scenario.arm_url
    if "://" in url:
        from swerve import urdf

        path = os.path.join(urdf.MODELS_DIR, url.split("/", 3)[-1])
    else:
        path = url
    content = Path(path).read_bytes()
    h = hashlib.sha256(content)
    h.update(f"v{GRID_CACHE_VERSION}".encode())
    h.update(
        repr(
            (
                scenario.link_radius,
                tuple(scenario.obstacle_center),
                scenario.obstacle_radius,
                scenario.obstacle_shape,
                None if scenario.obstacle_size is None else tuple(scenario.obstacle_size),
                scenario.obstacle_yaw,
                n,
            )
        ).encode()
    )
    return h.hexdigest()[:24]


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base, "swerve", "grids")


def torus_clearance(scenario: Scenario, n: int = DEFAULT_GRID) -> tuple[np.ndarray, np.ndarray]:
    """(axis, clearance): the grid axis (cell centres (i + 1/2) 2 pi / n, rad,
    for both joints) and the signed distance, m, at every (theta1, theta2),
    shape (n, n). Cached per geometry."""
    from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram

    key = _geometry_key(scenario, n)
    axis = (np.arange(n) + 0.5) * (2 * math.pi / n)
    if key in _GRIDS:
        return axis, _GRIDS[key]
    path = _cache_dir() / f"{key}.npy"
    try:
        clearance = np.load(path)
        if clearance.shape == (n, n):
            _GRIDS[key] = clearance
            return axis, clearance
    except (OSError, ValueError):
        pass
    swerve = make_swerve_diagram(dataclasses.replace(scenario, region=_NOWHERE), log_period=None)
    grid = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    clearance = clearance_along(swerve, grid).reshape(n, n)
    _GRIDS[key] = clearance
    try:  # a cache that cannot be written is no error
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.npy")
        np.save(tmp, clearance)
        os.replace(tmp, path)
    except OSError:
        pass
    return axis, clearance


@dataclasses.dataclass(frozen=True)
class RegionFit:
    """A fitted region and how it was found."""

    region: JointSpaceRegion
    k_bound: str
    grid: int
    margin: float
    coverage: float
    free_share: float
    colliding_points: int

    @property
    def area(self) -> float:
        return math.pi * self.region.a * self.region.b

    def toml(self) -> str:
        r = self.region
        return (
            "[region]\n"
            f"theta0 = [{r.theta0[0]!r}, {r.theta0[1]!r}]\n"
            f"a = {r.a!r}\n"
            f"b = {r.b!r}\n"
            f"phi0 = {r.phi0!r}\n"
            f"k = {r.k!r}                       # limited by {self.k_bound}\n"
        )

    def as_dict(self) -> dict:
        r = self.region
        return {
            "theta0": list(r.theta0),
            "a": r.a,
            "b": r.b,
            "phi0": r.phi0,
            "k": r.k,
            "a2": r.a2,
            "k_bound": self.k_bound,
            "area_rad2": self.area,
            "coverage": self.coverage,
            "s1_free_share": self.free_share,
            "colliding_points": self.colliding_points,
            "grid": self.grid,
            "margin_m": self.margin,
        }


def _obstacle_cells(scenario: Scenario, grid: int, margin: float, key: str, value):
    """(axis, colliding, points): the grid axis, the colliding grid mask and
    the colliding points unwrapped about their one component, rad; points is
    None when nothing collides. Raises ScenarioError (naming ``key``) when the
    joint-space obstacle has several components or wraps around the torus."""
    axis, clearance = torus_clearance(scenario, grid)
    colliding = clearance < margin
    if not colliding.any():
        return axis, colliding, None
    labels, count = fit.torus_components(colliding)
    if count > 1:
        raise ScenarioError(
            key,
            value,
            f"the joint-space obstacle has {count} separate components; one region covers one "
            "component (several obstacles are not supported yet)",
        )
    cells = fit.unwrap_component(labels, 1)
    if cells is None:
        raise ScenarioError(
            key,
            value,
            "the joint-space obstacle wraps around the torus (link 1 can touch the obstacle, so "
            "every theta2 collides for some theta1): no region star-shaped about one theta0 "
            "covers it, and the method does not apply; move the obstacle beyond link 1's reach",
        )
    return axis, colliding, (cells + 0.5) * (2 * math.pi / grid)


def fit_region(
    scenario: Scenario,
    *,
    grid: int = DEFAULT_GRID,
    margin: float = 0.0,
    k: float | None = None,
) -> RegionFit:
    """Fits S1 and k to the scenario's geometry (see the module and
    swerve.systems.fit). Raises ScenarioError, naming the region key, when the
    joint-space obstacle is empty, wraps around the torus or has several
    components, or when no k > 1 fits."""
    axis, colliding, points = _obstacle_cells(scenario, grid, margin, "region.fit", True)
    if points is None:
        raise ScenarioError(
            "region.fit",
            True,
            "the arm touches the obstacle nowhere (no configuration comes within region.margin "
            f"= {margin:g} m of it): there is nothing to avoid; give no region or move the "
            "obstacle within reach",
        )
    ellipse = fit.fit_ellipse(points, grow=2 * math.pi / grid)
    # theta0: the 2 pi copy nearest the reference (psi is defined on the plane
    # of theta, so it must squeeze the copy the reference passes).
    anchor = np.mean(
        [scenario.theta_initial(), *np.asarray(scenario.reference_waypoints, dtype=float)], axis=0
    )
    shift = np.round((np.asarray(ellipse.theta0) - anchor) / (2 * math.pi)) * 2 * math.pi
    ellipse = dataclasses.replace(ellipse, theta0=tuple(np.asarray(ellipse.theta0) - shift))
    named = {
        "the initial state": scenario.theta_initial(),
        "the final waypoint": np.asarray(scenario.reference_waypoints[-1], dtype=float),
    }
    if k is None:
        k_value, bound = fit.choose_k(ellipse, named)
    else:
        k_value, bound = float(k), "region.k (given)"
    if not k_value > 1.0:
        raise ScenarioError(
            "region.k",
            round(k_value, 4),
            f"no k > 1 fits: {bound} allows at most {k_value:.3f}; move the start or the goal "
            "away from the obstacle in joint space",
        )
    region = JointSpaceRegion(
        theta0=ellipse.theta0, a=ellipse.a, b=ellipse.b, phi0=ellipse.phi0, k=k_value
    )
    # The free share: S1's grid points that do not collide.
    grid_points = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1)
    in_s1 = fit.inside(ellipse, grid_points)
    free = float(np.count_nonzero(in_s1 & ~colliding) / max(1, np.count_nonzero(in_s1)))
    return RegionFit(
        region=region,
        k_bound=bound,
        grid=grid,
        margin=margin,
        coverage=float(fit.inside(ellipse, points).mean()),
        free_share=free,
        colliding_points=int(len(points)),
    )


def coverage(scenario: Scenario, region: JointSpaceRegion, *, grid: int = DEFAULT_GRID) -> float:
    """The share of the scenario's colliding configurations (on a grid x grid
    sampling of the torus) that ``region``'s S1 covers, 2 pi copies counted;
    1.0 when nothing collides. Raises ScenarioError as check_region's (b)."""
    _, _, points = _obstacle_cells(scenario, grid, 0.0, "obstacle", "the joint-space image")
    return 1.0 if points is None else float(fit.inside(region, points).mean())


def _in_s1_copy(region: JointSpaceRegion, points) -> np.ndarray:
    """Whether each point lies in a 2 pi copy of S1 other than the one about theta0."""
    return fit.inside(region, points) & ~fit.inside(region, points, wrapped=False)


def check_region(scenario: Scenario, *, grid: int = DEFAULT_GRID) -> None:
    """The checks every run passes before it starts (SPEC section 8), for a
    fitted or a hand-given region. Raises ScenarioError, whose message says
    what is wrong and what to do:

    (e) no waypoint, not the initial state and no reference segment lies in a
        2 pi copy of S1 (psi squeezes the copy about theta0 only);
    (d) the initial state and the final waypoint lie outside S2;
    (c) S2 lies inside its 2 pi square;
    (b) the joint-space obstacle is one bounded component that does not wrap;
    (a) S1 covers at least COVERAGE_MIN of it.
    """
    region = scenario.region
    start = scenario.theta_initial()
    waypoints = np.asarray(scenario.reference_waypoints, dtype=float)
    # (e) and (d) need no geometry: check them first.
    for key, theta in [("initial.theta", start)] + [
        (f"reference.waypoints[{i}]", w) for i, w in enumerate(waypoints)
    ]:
        if _in_s1_copy(region, theta):
            raise ScenarioError(
                key,
                [round(float(v), 6) for v in theta],
                "lies in a 2 pi copy of the obstacle region S1 (joint angles are periodic: "
                "it is S1 about theta0 + 2 pi n); move it out of S1",
            )
    for i, (a, b) in enumerate(zip(waypoints, waypoints[1:], strict=False)):
        n = max(2, int(np.abs(b - a).max() / 0.01) + 1)
        samples = a + np.outer(np.linspace(0.0, 1.0, n), b - a)
        hits = np.nonzero(_in_s1_copy(region, samples))[0]
        if len(hits):
            raise ScenarioError(
                "reference.waypoints",
                [a.tolist(), b.tolist()],
                f"segment {i + 1} passes through a 2 pi copy of S1 at theta = "
                f"{np.round(samples[hits[0]], 3).tolist()}; psi squeezes only the copy about "
                f"theta0 = {np.round(region.theta0, 4).tolist()}, so the arm would follow the "
                "reference into the obstacle there: shift theta0 by 2 pi, or the reference",
            )
    for key, theta, what in (
        ("initial.theta", start, "the arm would start"),
        (
            f"reference.waypoints[{len(waypoints) - 1}]",
            waypoints[-1],
            "the arm would settle at psi^-1(psi0(goal)), not at the goal",
        ),
    ):
        phi, r = fit.polar_about(region, theta)
        m = float(fit.mu_of(region, phi))
        if r < region.k * m:
            raise ScenarioError(
                key,
                [round(float(v), 6) for v in theta],
                f"lies inside S2 (r = {r:.3f} < k mu = {region.k * m:.3f}), where psi deforms the "
                f"reference and {what} off it; move it further from the obstacle in joint "
                f"space, or lower region.k below {r / m:.3f}",
            )
    # (c)
    square = fit.k_square_limit(region)
    if region.k >= square:
        raise ScenarioError(
            "region.k",
            region.k,
            f"S2 = k S1 reaches beyond the 2 pi square about theta0 (and meets its own 2 pi "
            f"copies) for k >= {square:.3f}; lower region.k or shrink the region",
        )
    # (b) and (a) from the geometry.
    covered = coverage(scenario, region, grid=grid)
    if covered < COVERAGE_MIN:
        raise ScenarioError(
            "region",
            f"coverage {100 * covered:.2f} %",
            f"S1 covers only {100 * covered:.2f} % of the configurations where the arm hits "
            f"the obstacle (at least {100 * COVERAGE_MIN:g} % is needed, or the arm collides "
            "where S1 does not reach): set [region] fit = true to fit it to the geometry, or "
            "run `swerve fit` and paste its [region] table",
        )


def k_for_reference(scenario: Scenario) -> Scenario:
    """``scenario`` with k lowered, where needed, so that its initial state and
    final waypoint lie outside S2 (SPEC section 8's rule, as the fit chooses
    k): for runs that swap the reference under one region (sweep, limits)."""
    region = scenario.region
    k, _ = fit.choose_k(
        region,
        {
            "start": scenario.theta_initial(),
            "goal": np.asarray(scenario.reference_waypoints[-1], dtype=float),
        },
        k_max=region.k,
    )
    if k >= region.k or k <= 1.0:
        return scenario  # unchanged; check_region says why when k cannot be lowered
    return scenario.replace(region=dataclasses.replace(region, k=k))
