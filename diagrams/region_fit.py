"""The region fitted from the scenario's own geometry (docs/reading.md, section 8).

The torus sampler of swerve.diagrams.fitting, for the paper's two joints: the
arm is posed on an N x N grid over the joint-space torus and measured with the
diagram's own SceneGraph query (swerve.diagrams.torus_grid, which caches the
grids); the math of the fit is in swerve.systems.fit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from swerve.diagrams.fit_record import FitRecord
from swerve.diagrams.planning import check_joint_limits
from swerve.diagrams.scenario import Scenario
from swerve.diagrams.torus_grid import DEFAULT_GRID, obstacle_clearances
from swerve.systems import fit
from swerve.systems.checks import ScenarioError
from swerve.systems.ellipsoid import EllipsoidRegion, nowhere


@dataclasses.dataclass(frozen=True)
class RegionFit(FitRecord):
    """A fitted region and how it was found.

    Attributes:
        region: the fitted region, an ellipse (a, b, phi0) in two joints.
        k_bound: what limited k (the default, the 2 pi square, the start or
            the goal, "region.k (given)", or another region).
        grid, margin: the sampling and margin it was fitted with.
        coverage: the share of its component's colliding samples inside S1.
        free_share: the share of S1's samples that do not collide.
        colliding_points: the samples of its component.
        obstacles: the indices of the obstacles whose joint-space images
            make up its component.
    """

    region: EllipsoidRegion
    k_bound: str
    grid: int
    margin: float
    coverage: float
    free_share: float
    colliding_points: int
    obstacles: tuple[int, ...] = (0,)
    kind: ClassVar[str] = "torus"

    @property
    def area(self) -> float:
        return math.pi * self.region.a * self.region.b

    def toml(self, table: str = "[region]") -> str:
        """The region as a scenario-file table: ``[region]`` for one region,
        ``[[regions]]`` for each of several."""
        r = self.region
        return (
            f"{table}\n"
            f"theta0 = [{r.theta0[0]!r}, {r.theta0[1]!r}]\n"
            f"a = {r.a!r}\n"
            f"b = {r.b!r}\n"
            f"phi0 = {r.phi0!r}\n"
            f"k = {r.k!r}                       # limited by {self.k_bound}\n"
        )

    def notes(self, which: str = "") -> str:
        """The fit's figures as comment lines (`swerve fit` prints them)."""
        d = self.as_dict()
        return (
            f"# {which}S1 covers {100 * d['coverage']:.2f} % of the {d['colliding_points']} "
            f"colliding grid points ({d['grid']} x {d['grid']} grid, margin {d['margin_m']:g} m);\n"
            f"# area {d['area_rad2']:.4f} rad^2; {100 * d['s1_free_share']:.1f} % of S1 is free;\n"
            f"# k = {d['k']:.4f} (a2 = {d['a2']:.5f}), limited by {d['k_bound']}.\n"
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
            "obstacles": list(self.obstacles),
            "grid": self.grid,
            "margin_m": self.margin,
        }


def regions_toml(fits: list[RegionFit]) -> str:
    """Fitted regions as scenario-file tables: one [region], or [[regions]]."""
    if len(fits) == 1:
        return fits[0].toml()
    return "\n".join(f.toml("[[regions]]") for f in fits)


@dataclasses.dataclass(frozen=True)
class _Component:
    points: np.ndarray  # unwrapped about the component, rad
    obstacles: tuple[int, ...]  # the obstacles whose images it holds


def _obstacle_names(scenario: Scenario, indices) -> str:
    if len(scenario.obstacles) == 1:
        return "the obstacle"
    return " and ".join(f"obstacles[{i}]" for i in indices)


def _obstacle_cells(scenario: Scenario, grid: int, margin: float, key: str, value):
    """(axis, colliding, components): the grid axis, the colliding grid mask
    (closer than ``margin`` to any obstacle) and its connected components on
    the torus, each with its points unwrapped about itself, rad, and the
    obstacles it holds. Raises ScenarioError (naming ``key``) when a
    component wraps around the torus."""
    axis, grids = obstacle_clearances(scenario, grid)
    own = [g < margin for g in grids]
    colliding = np.logical_or.reduce(own)
    components = []
    if not colliding.any():
        return axis, colliding, components
    labels, count = fit.torus_components(colliding)
    for label in range(1, count + 1):
        cells = fit.unwrap_component(labels, label)
        mask = labels == label
        obstacles = tuple(i for i, o in enumerate(own) if (o & mask).any())
        if cells is None:
            raise ScenarioError(
                key,
                value,
                f"the joint-space image of {_obstacle_names(scenario, obstacles)} wraps around "
                "the torus (link 1 can touch it, so every theta2 collides for some theta1): no "
                "region star-shaped about one theta0 covers it, and the method does not apply; "
                "move it beyond link 1's reach",
            )
        components.append(_Component((cells + 0.5) * (2 * math.pi / grid), obstacles))
    return axis, colliding, components


def _nearest_copy(ellipse: fit.Ellipse, scenario: Scenario) -> fit.Ellipse:
    """The ellipse moved by 2 pi n to the copy nearest the reference (psi is
    defined on the plane of theta, so it must squeeze the copy the reference
    passes)."""
    anchor = np.mean(
        [scenario.theta_initial(), *np.asarray(scenario.reference.waypoints, dtype=float)], axis=0
    )
    shift = np.round((np.asarray(ellipse.theta0) - anchor) / (2 * math.pi)) * 2 * math.pi
    return dataclasses.replace(ellipse, theta0=tuple(np.asarray(ellipse.theta0) - shift))


def fit_ellipses(scenario: Scenario, *, grid: int = DEFAULT_GRID, margin: float = 0.0):
    """(axis, colliding, components, ellipses): S1 fitted to each component of
    the joint-space obstacle (ordered by their obstacles), each the 2 pi copy
    nearest the reference, with no k yet (fit_regions chooses them). Raises
    ScenarioError when nothing collides or a component wraps."""
    axis, colliding, components = _obstacle_cells(scenario, grid, margin, "region.fit", True)
    if not components:
        raise ScenarioError(
            "region.fit",
            True,
            "the arm touches no obstacle anywhere (no configuration comes within region.margin "
            f"= {margin:g} m of one): there is nothing to avoid; give no region or move the "
            "obstacles within reach",
        )
    components.sort(key=lambda c: c.obstacles)
    ellipses = []
    for component in components:
        points = component.points
        if len(points) < 3:  # a sliver: fit its cells' corners instead
            h = math.pi / grid
            points = np.vstack([points + [dx, dy] for dx in (-h, h) for dy in (-h, h)])
        ellipse = fit.fit_ellipse(points, grow=2 * math.pi / grid)
        ellipses.append(_nearest_copy(ellipse, scenario))
    return axis, colliding, components, ellipses


def check_fit_arguments(scenario, *, grid, margin, k) -> None:
    """fit_regions' arguments, checked before any geometry is built."""
    from swerve.systems.checks import number

    if not isinstance(scenario, Scenario):
        raise ScenarioError("scenario", type(scenario).__name__, "must be a Scenario")
    if isinstance(grid, bool) or not isinstance(grid, int):
        raise ScenarioError("region.grid", grid, "must be a whole number")
    number("region.grid", grid)
    number("region.margin", margin, low=0, low_open=False)
    if k is not None:
        number("region.k", k, low=1)


def _check_ends_clear(scenario: Scenario) -> None:
    """The arm's start and goal are clear of every obstacle."""
    from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram

    alone = scenario.replace(regions=[nowhere()], **{"control.output_map": "polar"})
    swerve = make_swerve_diagram(alone, variant="none", log_period=None)
    last = len(scenario.reference.waypoints) - 1
    ends = {
        "initial.theta": scenario.theta_initial(),
        f"reference.waypoints[{last}]": np.asarray(scenario.reference.waypoints[-1], dtype=float),
    }
    for key, theta in ends.items():
        clearance = float(clearance_along(swerve, [theta])[0])
        if clearance < 0.0:
            what = "starts" if key == "initial.theta" else "would end"
            raise ScenarioError(
                key,
                theta.tolist(),
                f"the arm {what} in collision with an obstacle (clearance {clearance:.4f} m): "
                "no region can leave it outside; move it clear of the obstacles",
            )


TORUS_JOINTS = 2
"""The joints of the arms whose joint space the torus grid covers."""


def torus_fit_applies(arm) -> bool:
    """Whether the region of ``arm`` (a Scenario, or its number of joints) is
    fitted on the torus grid: the N x N grid (region.grid, ``swerve fit
    --grid``) and the coverage measured on an independent grid (``coverage``,
    ``swerve fit --verify``) sample the joint-space torus of two joints. An
    arm of any other number of joints is fitted from samples of its joints'
    box (the box fit, swerve.diagrams.joint_fit) or along its reference (the
    plane fit, swerve.diagrams.plane_fit), each reporting its own bound."""
    joints = arm if isinstance(arm, int) else arm.num_joints
    return joints == TORUS_JOINTS


def torus_checks_apply(scenario: Scenario) -> bool:
    """Whether the scenario's regions are checked on the torus grid: an arm
    the torus fit applies to, with elliptic regions (the torus fit's); any
    other region is checked as the box and plane fits' are."""
    return torus_fit_applies(scenario) and all(r.ellipse is not None for r in scenario.regions)


def fit_torus_regions(
    scenario: Scenario,
    *,
    grid: int = DEFAULT_GRID,
    margin: float = 0.0,
    k: float | None = None,
) -> list[RegionFit]:
    """One region per component of the joint-space obstacle, each fitted to
    its component with its own k (see the module and swerve.systems.fit),
    ordered by their obstacles. Each k is the largest that docs/reading.md, section 8
    allows the region alone; where two S2 would meet, fit.separate_k lowers
    both. Raises ScenarioError, naming the region key, when nothing
    collides, a component wraps around the torus, two regions cannot be
    separated, or no k > K_MIN (1.2) fits; or, before any of that, when the start or
    the goal is in collision (no region can leave either outside it). The
    torus sampler of swerve.diagrams.fitting.fit_regions, for two joints."""
    check_fit_arguments(scenario, grid=grid, margin=margin, k=k)
    axis, colliding, components, ellipses = fit_ellipses(scenario, grid=grid, margin=margin)
    ks, bounds = _torus_ks(scenario, components, ellipses, k)
    grid_points = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1)
    fits = []
    for component, ellipse, k_value, bound in zip(components, ellipses, ks, bounds, strict=True):
        # The free share: S1's grid points that do not collide.
        in_s1 = fit.inside(ellipse, grid_points)
        free = float(np.count_nonzero(in_s1 & ~colliding) / max(1, np.count_nonzero(in_s1)))
        fits.append(
            RegionFit(
                region=EllipsoidRegion(
                    theta0=ellipse.theta0, a=ellipse.a, b=ellipse.b, phi0=ellipse.phi0, k=k_value
                ),
                k_bound=bound,
                grid=grid,
                margin=margin,
                coverage=float(fit.inside(ellipse, component.points).mean()),
                free_share=free,
                colliding_points=int(len(component.points)),
                obstacles=component.obstacles,
            )
        )
    return fits


def _torus_ks(scenario: Scenario, components, ellipses, k) -> tuple[list, list]:
    """Each torus region's k (``k`` where given, else the largest the region
    alone allows, lowered where two S2 would meet) and what bounds it."""
    named = {
        "the initial state": scenario.theta_initial(),
        "the final waypoint": np.asarray(scenario.reference.waypoints[-1], dtype=float),
    }
    ks, bounds = [], []
    for component, ellipse in zip(components, ellipses, strict=True):
        if k is None:
            k_value, bound = fit.choose_k(ellipse, named)
        else:
            k_value, bound = float(k), "region.k (given)"
        if not k_value > fit.K_MIN:
            _check_ends_clear(scenario)  # the likeliest cause, said plainly
            raise ScenarioError(
                "region.k",
                round(k_value, 4),
                f"no k > {fit.K_MIN:g} fits the region of "
                f"{_obstacle_names(scenario, component.obstacles)}: "
                f"{bound} allows at most {k_value:.3f}; move the start or the goal away from it "
                "in joint space",
            )
        ks.append(k_value)
        bounds.append(bound)
    if k is None and len(ellipses) > 1:
        try:
            ks, shrunk = fit.separate_k(ellipses, ks)
        except ValueError as err:
            i, j = err.args
            raise ScenarioError(
                "region.fit",
                True,
                f"{_obstacle_names(scenario, components[i].obstacles)} and "
                f"{_obstacle_names(scenario, components[j].obstacles)} are too close in joint "
                f"space: their regions S1 come so close that no k >= {fit.K_MIN:g} "
                "keeps their S2 apart (each region needs S2 of its own); move them apart",
            ) from None
        for i, j in shrunk:
            bounds[i] = bounds[j] = f"regions {i} and {j} kept apart"
    return ks, bounds


def check_torus_mode(mode) -> None:
    if mode not in (True, False):
        raise ScenarioError(
            "region.fit",
            mode,
            f'"{mode}" fits arms of more than two joints; two joints take fit = true (the '
            "torus grid fit of the paper's arm)",
        )


def coverage(scenario: Scenario, regions=None, *, grid: int = DEFAULT_GRID) -> float:
    """The share of the scenario's colliding configurations (on a grid x grid
    sampling of the torus) that the S1 of ``regions`` (a region or several;
    the scenario's own by default) cover, 2 pi copies counted; 1.0 when
    nothing collides. Raises ScenarioError as check_torus_regions' (b)."""
    check_fit_arguments(scenario, grid=grid, margin=0.0, k=None)
    if regions is None:
        regions = scenario.regions
    elif isinstance(regions, EllipsoidRegion):
        regions = (regions,)
    _, _, components = _obstacle_cells(scenario, grid, 0.0, "obstacle", "the joint-space image")
    if not components:
        return 1.0
    points = np.vstack([c.points for c in components])
    return float(np.logical_or.reduce([fit.inside(r, points) for r in regions]).mean())


def _in_s1_copy(region: EllipsoidRegion, points) -> np.ndarray:
    """Whether each point lies in a 2 pi copy of S1 other than the one about theta0."""
    return fit.inside(region, points) & ~fit.inside(region, points, wrapped=False)


def check_torus_regions(scenario: Scenario, *, grid: int | None = None) -> float:
    """The checks every run of two joints' regions passes before it starts
    (docs/reading.md, sections 8 and 9), for fitted or hand-given regions,
    each region in turn: the torus part of swerve.diagrams.fitting.check_regions.
    Raises ScenarioError, whose message says what is wrong and what to do:

    (e) no waypoint, not the initial state and no reference segment lies in a
        2 pi copy of an S1 (psi squeezes the copy about theta0 only);
    (d) the initial state and the final waypoint lie outside every S2;
    (c) each S2 lies inside its 2 pi square, and the S2 closures are
        pairwise disjoint, 2 pi copies counted;
    (b) no component of the joint-space obstacle wraps around the torus;
    (a) the S1 cover at least fit.COVERAGE_MIN of it.

    The geometry is sampled on a ``grid`` x ``grid`` grid (by default the
    scenario's region.grid). Returns (a)'s share.
    """
    check_joint_limits(scenario)
    grid = scenario.fit.grid if grid is None else grid
    check_fit_arguments(scenario, grid=grid, margin=0.0, k=None)
    regions = scenario.regions
    several = len(regions) > 1
    start = scenario.theta_initial()
    waypoints = np.asarray(scenario.reference.waypoints, dtype=float)
    # (e), (d) and (c) need no geometry: check them first.
    for n, region in enumerate(regions):
        key_k = f"regions[{n}].k" if several else "region.k"
        s1 = f"S1 of regions[{n}]" if several else "S1"
        _check_off_s1_copies(region, s1, start, waypoints)
        _check_outside_s2(region, s1, key_k, start, waypoints)
        square = fit.k_square_limit(region)
        if region.k >= square:
            raise ScenarioError(
                key_k,
                region.k,
                f"S2 = k S1 reaches beyond the 2 pi square about theta0 (and meets its own 2 pi "
                f"copies) for k >= {square:.3f}; lower {key_k} or shrink the region",
            )
    _check_apart(regions)
    # (b) and (a) from the geometry.
    covered = coverage(scenario, grid=grid)
    if covered < fit.COVERAGE_MIN:
        raise ScenarioError(
            "regions" if several else "region",
            f"coverage {100 * covered:.2f} %",
            f"S1 covers only {100 * covered:.2f} % of the configurations where the arm hits "
            f"an obstacle (at least {100 * fit.COVERAGE_MIN:g} % is needed, or the arm collides "
            "where S1 does not reach): set [region] fit = true to fit it to the geometry, or "
            "run `swerve fit` and paste its tables",
        )
    return covered


def _check_off_s1_copies(region, s1: str, start, waypoints) -> None:
    """(e): the start, the waypoints and the segments between them stay out
    of every 2 pi copy of S1."""
    for key, theta in [("initial.theta", start)] + [
        (f"reference.waypoints[{i}]", w) for i, w in enumerate(waypoints)
    ]:
        if _in_s1_copy(region, theta):
            raise ScenarioError(
                key,
                [round(float(v), 6) for v in theta],
                f"lies in a 2 pi copy of the obstacle region {s1} (joint angles are "
                "periodic: it is S1 about theta0 + 2 pi n); move it out of S1",
            )
    for i, (a, b) in enumerate(zip(waypoints, waypoints[1:], strict=False)):
        m = max(2, int(np.abs(b - a).max() / 0.01) + 1)
        samples = a + np.outer(np.linspace(0.0, 1.0, m), b - a)
        hits = np.nonzero(_in_s1_copy(region, samples))[0]
        if len(hits):
            raise ScenarioError(
                "reference.waypoints",
                [a.tolist(), b.tolist()],
                f"segment {i + 1} passes through a 2 pi copy of {s1} at theta = "
                f"{np.round(samples[hits[0]], 3).tolist()}; psi squeezes only the copy about "
                f"theta0 = {np.round(region.theta0, 4).tolist()}, so the arm would follow the "
                "reference into the obstacle there: shift theta0 by 2 pi, or the reference",
            )


def _check_outside_s2(region, s1: str, key_k: str, start, waypoints) -> None:
    """(d): the start and the final waypoint lie outside S2."""
    for key, theta, what in (
        ("initial.theta", start, "the arm would start off it"),
        (
            f"reference.waypoints[{len(waypoints) - 1}]",
            waypoints[-1],
            "the arm would settle at psi^-1(P(goal)), not at the goal",
        ),
    ):
        phi, r = fit.polar_about(region, theta)
        m = float(fit.mu_of(region, phi))
        if r < region.k * m:
            raise ScenarioError(
                key,
                [round(float(v), 6) for v in theta],
                f"lies inside {s1.replace('S1', 'S2')} (r = {r:.3f} < k mu = "
                f"{region.k * m:.3f}), where psi deforms the reference, so {what}; "
                "move it further from the obstacle in joint space, or lower "
                f"{key_k} below {r / m:.3f}",
            )


def _check_apart(regions) -> None:
    """(c): the S2 closures are pairwise disjoint, 2 pi copies counted."""
    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            if not fit.overlap(regions[i], regions[i].k, regions[j], regions[j].k):
                continue
            touching = fit.overlap(regions[i], 1.0, regions[j], 1.0)
            raise ScenarioError(
                "regions",
                f"regions[{i}] and regions[{j}]",
                "their S2 meet (2 pi copies counted); each squeeze needs an S2 of its own "
                "(docs/reading.md, section 9): "
                + (
                    "their S1 meet too, so no k separates them: these obstacles are too "
                    "close in joint space for one region each; fit one region to both, or "
                    "move them apart"
                    if touching
                    else f"lower regions[{i}].k or regions[{j}].k (or set [region] fit = "
                    "true, which chooses them)"
                ),
            )
