"""The one fit-and-check pipeline of the obstacle regions: where a scenario's
regions come from and what every run checks of them (docs/reading.md,
sections 8, 9, 11 and 12).

A fit samples the joint-space obstacle with one of three samplers and fits
ellipsoid regions to what it finds:

- ``"torus"``: the grid over the joint-space torus of the paper's two joints
  (swerve.diagrams.region_fit), one region per connected component;
- ``"box"``: a scrambled Sobol sample of the joints' box of an n-joint arm
  (swerve.diagrams.joint_fit), one region per obstacle;
- ``"plane"``: a grid in the plane of each colliding stretch of the
  reference (swerve.diagrams.plane_fit), one region of rank 2 per stretch.

The scenario's ``[region] fit`` picks the sampler: ``true`` takes the torus for
two joints and, for more, the box where its regions pass the run's checks and
the plane where they do not. The box and plane samplers and the checks
measure the geometry the same way (swerve.diagrams.planning; the torus grid
with the diagram's own clearance monitor, swerve.diagrams.torus_grid), and
fits, refusals and grids are kept in one cache folder
(swerve.diagrams.fit_cache).

check_regions is what every run checks before it starts, for fitted or
hand-given regions alike; check_scenario adds what needs the diagram's
models.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from swerve.diagrams import box_coverage, joint_fit, plane_checks, plane_fit, region_fit
from swerve.diagrams.budget import WallTimeExceeded
from swerve.diagrams.planning import check_joint_limits
from swerve.diagrams.scenario import Scenario
from swerve.diagrams.swerve_diagram import SwerveDiagram, clearance_along, make_swerve_diagram
from swerve.systems.checks import ScenarioError, format_value, instance
from swerve.systems.fit import choose_k
from swerve.systems.plane import guarantee


def sampler_for(scenario: Scenario, mode: bool | str = True) -> str:
    """The sampler a fit of ``mode`` (a scenario's ``[region] fit``: true,
    "box" or "plane") uses on the scenario's arm: "torus", "box", "plane",
    or "box, else plane" for an n-joint arm's fit = true."""
    if region_fit.torus_fit_applies(scenario):
        region_fit.check_torus_mode(mode)
        return "torus"
    if mode in ("box", "plane"):
        return mode
    return "box, else plane"


def fit_regions(
    scenario: Scenario,
    *,
    grid: int = region_fit.DEFAULT_GRID,
    margin: float = 0.0,
    k: float | None = None,
    mode: bool | str = True,
) -> list:
    """The scenario's regions, fitted with the sampler ``mode`` picks (see
    the module): a list of fit records (swerve.diagrams.fit_record.FitRecord:
    each sampler's RegionFit, JointRegionFit or PlaneRegionFit), each with
    its ``region``, ``k_bound``, ``kind`` and ``guarantee``, ordered by their
    obstacles. ``grid`` is the torus sampler's; ``margin`` counts poses
    that near an obstacle as colliding; ``k`` is every region's k where
    given, else each sampler chooses the largest its rules allow. Raises
    ScenarioError naming what failed and what to change."""
    instance("scenario", scenario, Scenario)
    sampler = sampler_for(scenario, mode)
    if sampler == "torus":
        return region_fit.fit_torus_regions(scenario, grid=grid, margin=margin, k=k)
    from swerve.diagrams.arm_model import check_model

    check_model(scenario)  # a model that cannot be used is no fit's refusal
    if sampler == "plane":
        return plane_fit.fit_plane_regions(scenario, margin=margin, k=k)
    if sampler == "box":
        return joint_fit.fit_joint_regions(scenario, margin=margin, k=k)
    return _box_else_plane(scenario, margin, k)


def _box_else_plane(scenario: Scenario, margin: float, k) -> list:
    """The box fit where its regions pass the run's checks, else the plane fit."""
    try:
        fits = joint_fit.fit_joint_regions(scenario, margin=margin, k=k)
        _check_joint_space_regions(scenario.replace(regions=[f.region for f in fits]))
        return fits
    except ScenarioError as box:
        if not box.key.startswith("region"):
            raise  # not the region's refusal: the input itself
        try:
            fits = plane_fit.fit_plane_regions(scenario, margin=margin, k=k)
            why = f"{box.key} = {format_value(box.value)}: {box.accepted}"
            return [dataclasses.replace(f, instead_of=why) for f in fits]
        except ScenarioError as flat:
            raise ScenarioError(
                "region.fit",
                True,
                f"neither fit serves: the plane fit: {flat.accepted}; the box fit: {box.key} = "
                f"{format_value(box.value)}: {box.accepted}",
            ) from None


def fit_region(
    scenario: Scenario,
    *,
    grid: int = region_fit.DEFAULT_GRID,
    margin: float = 0.0,
    k: float | None = None,
):
    """The one fitted region of a scenario whose joint-space obstacle is one
    component (fit_regions, which this calls, fits several)."""
    fits = fit_regions(scenario, grid=grid, margin=margin, k=k)
    if len(fits) > 1:
        raise ScenarioError(
            "region.fit",
            True,
            f"the joint-space obstacle has {len(fits)} components, one region each: use "
            "fit_regions",
        )
    return fits[0]


@dataclasses.dataclass(frozen=True)
class RegionChecks:
    """What check_regions measured of a scenario's regions, for the run's
    record (swerve.diagrams.run.SimulationResult.checks) and its report.

    Attributes:
        guarantee: what the regions promise (swerve.systems.plane.guarantee).
        coverage: the share of the colliding configurations S1 covers: on the
            torus grid (two joints, a float), or the box's sample's
            (estimate, one-sided 95 % lower bound, colliding poses, poses);
            None where every region is a plane region.
        plane_clearance_m: the deformed reference's least clearance where a
            plane region deforms it (None without plane regions).
    """

    guarantee: str
    coverage: float | tuple | None = None
    plane_clearance_m: float | None = None


def check_regions(scenario: Scenario, *, grid: int | None = None) -> RegionChecks:
    """The checks every run passes before it starts, for fitted or hand-given
    regions; returns what they measured (RegionChecks). Raises
    ScenarioError, whose message says what is wrong and what to do:

    - elliptic regions of two joints (region_fit.torus_checks_apply):
      swerve.diagrams.region_fit.check_torus_regions
      (no reference in a 2 pi copy of an S1, the start and the goal outside
      every S2, each S2 inside its 2 pi square and the S2 apart, the
      coverage on a ``grid`` x ``grid`` grid, by default region.grid);
    - any other: the start and the goal outside every S2, each box region's
      S2 inside the joints' box, the S2 apart
      (swerve.diagrams.joint_fit.check_joint_regions); each plane region's
      plane check (swerve.diagrams.plane_checks.check_plane_regions); the box
      regions' coverage bound (swerve.diagrams.box_coverage.check_joint_coverage);
    - and for every arm, the deformed reference inside the joints' position
      limits (swerve.diagrams.planning.check_joint_limits).
    """
    instance("scenario", scenario, Scenario)
    if region_fit.torus_checks_apply(scenario):
        coverage = region_fit.check_torus_regions(scenario, grid=grid)
        return RegionChecks(guarantee(scenario.regions), coverage)
    return _check_joint_space_regions(scenario)


def _check_joint_space_regions(scenario: Scenario) -> RegionChecks:
    joint_fit.check_joint_regions(scenario)
    clearance = plane_checks.check_plane_regions(scenario)
    coverage = box_coverage.check_joint_coverage(scenario)
    check_joint_limits(scenario)
    return RegionChecks(guarantee(scenario.regions), coverage, clearance)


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


def check_scenario(scenario: Scenario, *, variant: bool = True) -> None:
    """Everything about a scenario that needs the models, checked without
    simulating: the arm's model loads as an arm the method can drive, the
    scenario's variant runs its psi (with ``variant``; a command that runs
    variants of its own passes False), the arm does not start in collision,
    and the regions pass check_regions. Raises ScenarioError."""
    try:
        swerve = make_swerve_diagram(scenario, variant=None if variant else "none", log_period=None)
    except (ScenarioError, WallTimeExceeded):
        raise  # (the budget's end is the command's, not the model's)
    except (RuntimeError, ValueError) as err:  # what load_model did not foresee
        from swerve.diagrams.drake_messages import plain

        raise ScenarioError(
            "arm.urdf", scenario.arm.urdf, f"could not be used: {plain(err)}"
        ) from None
    check_start(swerve)
    check_regions(scenario)


def k_for_reference(scenario: Scenario) -> Scenario:
    """``scenario`` with each k lowered, where needed, so that its initial
    state and final waypoint lie outside every S2 (docs/reading.md, section 8's rule, as
    the fit chooses k): for runs that swap the reference under the same
    regions (sweep, limits)."""
    named = {
        "start": scenario.theta_initial(),
        "goal": np.asarray(scenario.reference.waypoints[-1], dtype=float),
    }
    torus = region_fit.torus_checks_apply(scenario)  # else the box and plane fits' rule
    regions = []
    for region in scenario.regions:
        if torus:
            k, _ = choose_k(region, named, k_max=region.k)
        else:
            k = min([region.k] + [0.98 * float(region.rho(p)) for p in named.values()])
        # unchanged where k cannot be lowered: check_regions says why
        regions.append(dataclasses.replace(region, k=k) if region.k > k > 1.0 else region)
    return scenario.replace(regions=regions)
