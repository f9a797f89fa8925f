"""The box fit's coverage check (docs/reading.md, section 11): the share of
the colliding poses of an independent i.i.d. sample of the joints' box that
the regions' S1 cover, reported as a one-sided 95 % lower confidence bound,
which must reach COVERAGE_MIN. A plane region has the plane check instead
(swerve.diagrams.plane_checks).

The result is cached per geometry and S1 (not k); a fit of one region seeds
it with its own check sample, so the run need not draw another.
"""

from __future__ import annotations

import numpy as np

from swerve.diagrams.planning import collisions, geometry_key, planning
from swerve.diagrams.scenario import Scenario
from swerve.systems import sampled_fit
from swerve.systems.checks import ScenarioError
from swerve.systems.fit import COVERAGE_MIN
from swerve.systems.plane import is_plane_region


def seed_coverage(scenario: Scenario, fits, margin: float) -> None:
    """The fit's own check sample (i.i.d., independent of the fit) is the
    run's coverage check of its one region: the run need not draw another."""
    if len(fits) == 1 and margin == 0.0:
        f = fits[0].fit
        drawn = (f.coverage, f.coverage_bound, f.check_colliding, f.check_samples)
        _COVERAGE[_coverage_key(scenario, [fits[0].region], 1)] = drawn


def _coverage_key(scenario: Scenario, regions, seed: int) -> tuple:
    """The coverage of S1 depends on the geometry and each S1, not on k."""
    shapes = tuple((tuple(r.theta0), tuple(map(tuple, r.matrix))) for r in regions)
    return (geometry_key(scenario), shapes, seed)


_COVERAGE: dict = {}


CHECK_BATCH = 4096
"""Poses per batch of the coverage check."""


CHECK_MAX = 1 << 19
"""The most poses the coverage check draws."""


def joint_coverage(scenario: Scenario, *, seed: int = 1) -> tuple:
    """(point estimate, one-sided 95 % lower bound, colliding poses, poses) of
    the share of colliding poses that the scenario's S1 cover, on i.i.d.
    uniform poses of the joints' box drawn in batches until 1.5 x
    samples_for_bound() of them collide (or CHECK_MAX are drawn); cached per
    geometry and regions."""
    key = _coverage_key(scenario, scenario.regions, seed)
    if key in _COVERAGE:
        return _COVERAGE[key]
    model = planning(scenario)
    rng = np.random.default_rng(seed)
    oracle = collisions(scenario)
    wanted = 1.5 * sampled_fit.samples_for_bound(COVERAGE_MIN)
    hits, drawn = [], 0
    while drawn < CHECK_MAX and sum(len(h) for h in hits) < wanted:
        poses = rng.uniform(model.lower, model.upper, size=(CHECK_BATCH, len(model.lower)))
        hits.append(poses[oracle(poses)[0]])
        drawn += CHECK_BATCH
    hits = np.vstack(hits)
    covered = np.zeros(len(hits), dtype=bool)
    for region in scenario.regions:
        covered |= sampled_fit.points_in_s1(region.matrix, np.asarray(region.theta0), hits)
    total = len(hits)
    result = (
        float(covered.mean()) if total else 1.0,
        sampled_fit.coverage_bound(int(covered.sum()), total) if total else 1.0,
        total,
        drawn,
    )
    if len(_COVERAGE) >= 64:
        _COVERAGE.clear()
    _COVERAGE[key] = result
    return result


def forget_coverage(scenario: Scenario) -> None:
    """Drops the cached coverage of the scenario's regions, so that the next
    check draws the run's own sample (as a run in a new process does)."""
    _COVERAGE.pop(_coverage_key(scenario, scenario.regions, 1), None)


def check_joint_coverage(scenario: Scenario) -> tuple | None:
    """The coverage check of the box fit's regions: a one-sided 95 % lower
    bound of at least COVERAGE_MIN on an independent sample (a plane region
    has the plane check instead: swerve.diagrams.plane_checks). Returns
    joint_coverage's (estimate, bound, colliding poses, poses), or None where
    every region is a plane region."""
    if all(is_plane_region(r) for r in scenario.regions):
        return None
    several = len(scenario.regions) > 1
    estimate, lower_bound, total, poses = joint_coverage(scenario)
    if lower_bound < COVERAGE_MIN:
        raise ScenarioError(
            "regions" if several else "region",
            f"coverage bound {100 * lower_bound:.2f} %",
            f"S1 covers {100 * estimate:.2f} % of the {total} colliding poses of {poses} "
            f"sampled, a one-sided 95 % lower bound of {100 * lower_bound:.2f} % (at least "
            f"{100 * COVERAGE_MIN:g} % is needed): set [region] fit = true, or run `swerve fit`",
        )
    return estimate, lower_bound, total, poses
