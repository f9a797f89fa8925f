"""Regions in n joints: fitted from sampled collisions, and checked before a run
(docs/reading.md, section 11).

The paper's 2-D grid over the torus (swerve.diagrams.region_fit) does not
scale to n joints (400^n poses). Here the joints' box is sampled with a
scrambled Sobol sequence instead, each pose measured with SceneGraph against
the arm's own collision geometry (swerve.systems.sampled_fit has the math):

- the box: each driven joint's position limits, or a 2 pi interval centred on
  the reference's mid-range for a joint without limits;
- the fit: one ellipsoid per obstacle, in the joints that move a link the
  obstacle touches (the others are left free: S1 is a cylinder along them),
  grown by the sampling resolution; its coverage is reported as a one-sided
  95 % lower confidence bound on an independent sample;
- the checks here: the start and the goal outside every S2, each S2 inside
  the box, the S2 pairwise disjoint (check_joint_regions); the coverage bound
  of at least COVERAGE_MIN is swerve.diagrams.box_coverage's, the deformed
  reference D^-1(theta_r) inside the joints' position limits
  swerve.diagrams.planning's, and swerve.diagrams.fitting.check_regions makes
  them all.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from swerve.diagrams.box_coverage import seed_coverage
from swerve.diagrams.fit_cache import cached_or_refused, fit_file_key, read_cache, write_cache
from swerve.diagrams.fit_record import FitRecord
from swerve.diagrams.planning import collisions, planning
from swerve.diagrams.scenario import Scenario
from swerve.systems import sampled_fit
from swerve.systems.checks import ScenarioError
from swerve.systems.ellipsoid import EllipsoidRegion
from swerve.systems.fit import K_MAX, K_MIN, keep_apart
from swerve.systems.plane import is_plane_region

MIN_COLLIDING = 200
"""The fewest colliding poses a fit is made from: with fewer, the fit draws
four times as many poses (up to MAX_FIT_SAMPLES)."""

MAX_FIT_SAMPLES = 1 << 18
"""The most poses a fit draws."""


@dataclasses.dataclass(frozen=True)
class JointRegionFit(FitRecord):
    """One region fitted in n joints, with the figures the fit reports.

    Attributes:
        region: the EllipsoidRegion (theta0, L, k).
        k_bound: what limits k.
        fit: the sampled fit (swerve.systems.sampled_fit.SampledFit).
        obstacles: the indices of the obstacles it covers.
        margin: the clearance counted as collision, m.
    """

    region: EllipsoidRegion
    k_bound: str
    fit: sampled_fit.SampledFit
    obstacles: tuple
    margin: float
    kind: ClassVar[str] = "box"

    def toml(self, table: str = "[region]") -> str:
        """The region as a scenario file's table."""
        return region_toml(self.region, table)

    def notes(self, which: str = "") -> str:
        """The fit's figures as comment lines (`swerve fit` prints them)."""
        f = self.fit
        joints = ", ".join(str(j + 1) for j in np.nonzero(f.joints)[0])
        return (
            f"# {which}box fit: the guarantee holds for every reference;\n"
            f"# S1 covers {100 * f.coverage:.2f} % of the {f.check_colliding} colliding "
            f"poses of {f.check_samples} i.i.d. ones: at least {100 * f.coverage_bound:.2f} % "
            "(one-sided 95 % bound);\n"
            f"# fitted to {f.colliding} of {f.samples} Sobol poses in joints {joints} (grown by "
            f"{f.grow:.3f} rad), margin {self.margin:g} m, in {f.wall_s:.1f} s;\n"
            f"# S1 fills {100 * f.box_share:.1f} % of the joints' box; k = {self.region.k:.4f}, "
            f"limited by {self.k_bound}.\n"
        )

    def as_dict(self) -> dict:
        f = self.fit
        return {
            "kind": "box",
            "guarantee": "every reference",
            "theta0": list(self.region.theta0),
            "L": [list(r) for r in self.region.L],
            "k": self.region.k,
            "k_bound": self.k_bound,
            "joints": [int(j) for j in np.nonzero(f.joints)[0]],
            "samples": f.samples,
            "colliding": f.colliding,
            "coverage": f.coverage,
            "coverage_bound": f.coverage_bound,
            "check_samples": f.check_samples,
            "box_share": f.box_share,
            "fit_wall_s": f.wall_s,
            "obstacles": list(self.obstacles),
            "margin": self.margin,
        }


def region_toml(region: EllipsoidRegion, table: str, digits: int = 6, k_digits: int = 4) -> str:
    """An ellipsoid region (theta0, L, k) as a scenario file's table."""
    theta0 = ", ".join(f"{v:.{digits}g}" for v in region.theta0)
    rows = ",\n    ".join(
        "[" + ", ".join(f"{v:.{digits}g}" for v in row) + "]" for row in region.matrix
    )
    return f"{table}\ntheta0 = [{theta0}]\nL = [\n    {rows},\n]\nk = {region.k:.{k_digits}g}\n"


def k_limit(region: EllipsoidRegion, lower, upper, named: dict) -> tuple[float, str, int | None]:
    """(k, why, joint): the largest k <= K_MAX that keeps S2 inside the box
    [lower, upper] (and inside one 2 pi period of each joint) and each named
    point outside S2, what bounds it, and the joint whose room bounds it
    (None when it is not the box)."""
    L = region.matrix
    extent = np.linalg.norm(np.linalg.pinv(L), axis=1)  # S1's half-width along each joint
    theta0 = np.asarray(region.theta0)
    k, why, joint = K_MAX, f"k <= {K_MAX:g}", None
    # A joint whose column of L is not zero must lie in L's row space, or S1
    # is unbounded along a slanted direction that moves it.
    P = region._P
    for j in np.nonzero(np.abs(L).sum(axis=0) > 1e-12)[0]:
        if np.linalg.norm(P[:, j] - np.eye(len(theta0))[:, j]) > 1e-9:
            return 0.0, f"S1 unbounded along a direction that moves joint {j + 1}", int(j)
    for j in np.nonzero(extent > 1e-12)[0]:
        room = min(theta0[j] - lower[j], upper[j] - theta0[j], math.pi)
        if room / extent[j] < k:
            k, why, joint = room / extent[j], f"S2 inside the box of joint {j + 1}", int(j)
    for name, theta in named.items():
        rho = float(region.rho(np.asarray(theta, dtype=float)))
        if rho < k:
            k, why, joint = rho, f"{name} outside S2", None
    return k, why, joint


def fit_joint_regions(
    scenario: Scenario,
    *,
    margin: float | None = None,
    samples: int | None = None,
    seed: int | None = None,
    k: float | None = None,
) -> list[JointRegionFit]:
    """One region per obstacle, fitted to the poses where the arm hits it,
    with the largest k the checks allow (k_limit, 0.98 of it), or ``k``.

    Raises:
        ScenarioError: nothing collides with an obstacle, the start or the goal
            collides, or no k > K_MIN fits.
    """
    settings = scenario.fit
    margin = settings.margin if margin is None else margin
    samples = settings.fit_samples if samples is None else samples
    seed = settings.fit_seed if seed is None else seed
    key = fit_file_key(scenario, margin, samples, seed, k)
    cached = _read_fits(key)
    if cached is not None and _fits_hold(scenario, cached, margin, k):
        seed_coverage(scenario, cached, margin)
        return cached  # (a cache that fails its checks is refitted and rewritten)
    fits = cached_or_refused(key, lambda: _fit_joint_regions(scenario, margin, samples, seed, k))
    _write_fits(key, fits)
    seed_coverage(scenario, fits, margin)
    return fits


def _fit_joint_regions(scenario: Scenario, margin, samples, seed, k) -> list[JointRegionFit]:
    named = {
        "the initial state": scenario.theta_initial(),
        "the final waypoint": np.asarray(scenario.reference.waypoints[-1], dtype=float),
    }
    fits = []
    for index in range(len(scenario.obstacles)):
        oracle = collisions(scenario, margin, obstacle=index)
        for name, theta in named.items():
            if oracle(theta[None, :])[0][0]:
                key = "initial.theta" if "initial" in name else "reference.waypoints"
                raise ScenarioError(
                    key, np.round(theta, 4).tolist(), f"{name} collides with obstacle {index}"
                )
        fit, region, bound, why = _fit_one(scenario, oracle, index, named, samples, seed)
        chosen = min(K_MAX, 0.98 * bound) if k is None else float(k)
        if not chosen > K_MIN:
            advice = (
                "the obstacle's joint-space image is too long for an S2 with room to squeeze "
                "inside the joints' box (a link sweeps through the obstacle over a wide range of "
                "joint angles): a smaller obstacle, or one nearer the edge of the arm's reach, "
                "has a smaller one"
                if "box" in why
                else "move the start or the goal away from it in joint space"
            )
            given = k is not None  # name the user's k, else the fit that found none
            raise ScenarioError(
                "region.k" if given else "region.fit",
                round(chosen, 4) if given else "box",
                f"no k > {K_MIN:g} fits the region of obstacle {index} ({why} allows at most "
                f"{bound:.3f}; S1 fills {100 * fit.box_share:.1f} % of the joints' box): {advice}",
            )
        region = dataclasses.replace(region, k=chosen)
        fits.append(JointRegionFit(region, why if k is None else "region.k (given)", fit,
                                   (index,), margin))  # fmt: skip
    return kept_apart(fits) if k is None else fits


def kept_apart(fits: list) -> list:
    """The fits (of the box or the plane fit) with the k of any two whose S2
    meet lowered together until their S2 are apart, by the one rule of
    swerve.systems.fit.keep_apart; refused where that takes k to K_MIN."""
    regions = [f.region for f in fits]

    def meet(i, j, k_i, k_j):
        first = dataclasses.replace(regions[i], k=k_i)
        return _regions_meet(first, dataclasses.replace(regions[j], k=k_j), 1.0)

    try:
        ks, shrunk = keep_apart([r.k for r in regions], meet, K_MIN)
    except ValueError as err:
        raise _too_close(fits, *err.args) from None
    bounds = {}
    for i, j in shrunk:  # a region in several pairs: the last one that lowered it
        if min(ks[i], ks[j]) <= K_MIN:  # apart only at K_MIN itself: no k > K_MIN
            raise _too_close(fits, i, j)
        bounds[i] = bounds[j] = f"regions {i} and {j} kept apart"
    return [
        dataclasses.replace(f, region=dataclasses.replace(f.region, k=k), k_bound=bounds[n])
        if n in bounds
        else f
        for n, (f, k) in enumerate(zip(fits, ks, strict=True))
    ]


def _too_close(fits, i: int, j: int) -> ScenarioError:
    return ScenarioError(
        "region.fit",
        "the regions' S2 meet",
        f"regions {i} and {j} (of obstacles {', '.join(map(str, fits[i].obstacles))} and "
        f"{', '.join(map(str, fits[j].obstacles))}) are too close in joint space: they "
        f"meet for every k > {K_MIN:g} (each squeeze needs an S2 of its own); move the "
        "obstacles, or the reference's stretches that pass them, apart",
    )


def _read_fits(key: str) -> list[JointRegionFit] | None:
    """The cached fits of this geometry and settings, or None (no file, or
    one that does not hold them: see _fit_of)."""
    data = read_cache(key)
    if not isinstance(data, list) or not data:
        return None
    try:
        return [_fit_of(d) for d in data]
    except (ValueError, KeyError, TypeError, AttributeError, ScenarioError):
        return None


def _fit_of(d: dict) -> JointRegionFit:
    """One cached fit, its numbers of the kinds and shapes a fit has;
    raises (ValueError, KeyError, TypeError, ScenarioError) otherwise."""
    fit = d["fit"]
    arrays = {name: np.asarray(fit[name], dtype=float) for name in ("theta0", "L")}
    arrays["joints"] = np.asarray(fit["joints"], dtype=bool)
    numbers = {name: float(fit[name]) for name in _FIT_NUMBERS}
    counts = {name: int(fit[name]) for name in _FIT_COUNTS}
    if not all(math.isfinite(v) for v in numbers.values()) or min(counts.values()) < 0:
        raise ValueError("a cached fit's number is not finite, or a count is negative")
    if not (0.0 <= numbers["coverage_bound"] <= numbers["coverage"] <= 1.0):
        raise ValueError("a cached fit's coverage is not a share")
    obstacles = tuple(int(i) for i in d["obstacles"])
    if not isinstance(d["k_bound"], str) or not obstacles:
        raise ValueError("a cached fit's k_bound or obstacles")
    return JointRegionFit(
        region=EllipsoidRegion(theta0=tuple(d["theta0"]), L=d["L"], k=d["k"]),
        k_bound=d["k_bound"],
        fit=sampled_fit.SampledFit(**arrays, **numbers, **counts),
        obstacles=obstacles,
        margin=float(d["margin"]),
    )


_FIT_NUMBERS = ("grow", "coverage", "coverage_bound", "box_share", "wall_s")
_FIT_COUNTS = ("samples", "colliding", "check_samples", "check_colliding")


def _fits_hold(scenario: Scenario, fits, margin: float, k) -> bool:
    """Whether cached fits are fits of this scenario that a fresh fit would
    pass: one region per obstacle in order, of the arm's joints, fitted with
    this margin, each k the one given, or above K_MIN and within what
    k_limit allows it, and the S2 apart."""
    n, model = scenario.num_joints, planning(scenario)
    named = {
        "the initial state": scenario.theta_initial(),
        "the final waypoint": np.asarray(scenario.reference.waypoints[-1], dtype=float),
    }
    if [f.obstacles for f in fits] != [(i,) for i in range(len(scenario.obstacles))]:
        return False
    for f in fits:
        region = f.region
        if len(region.theta0) != n or f.margin != margin or f.fit.joints.shape != (n,):
            return False
        if k is not None:
            if region.k != float(k):
                return False
            continue
        bound = k_limit(region, model.lower, model.upper, named)[0]
        if not (K_MIN < region.k <= bound + 1e-9):
            return False
    return all(
        not _regions_meet(a.region, b.region, 1.0)
        for i, a in enumerate(fits)
        for b in fits[i + 1 :]
    )


def _write_fits(key: str, fits) -> None:
    """Caches the fits; a cache that cannot be written is no error."""
    data = [
        {
            "theta0": list(f.region.theta0),
            "L": [list(r) for r in f.region.L],
            "k": float(f.region.k),
            "k_bound": f.k_bound,
            "obstacles": list(f.obstacles),
            "margin": f.margin,
            "fit": {
                name: (value.tolist() if isinstance(value, np.ndarray) else value)
                for name, value in dataclasses.asdict(f.fit).items()
            },
        }
        for f in fits
    ]
    write_cache(key, data)


def _fit_one(scenario, oracle, index, named, samples, seed):
    """(fit, region, k bound, why) of one obstacle. Where S2 cannot fit in the
    box along a joint (the colliding poses span its whole range, e.g. a joint
    that turns a link which also hits with the joint anywhere), that joint is
    dropped and the fit repeated: S1 is then a cylinder along it."""
    model = planning(scenario)
    joints = None
    while True:
        try:
            fit = sampled_fit.fit_sampled(
                oracle, model.lower, model.upper, ancestors=model.ancestors,
                count=samples, seed=seed, joints=joints,
            )  # fmt: skip
        except ValueError as err:
            raise ScenarioError("region.fit", True, f"obstacle {index}: {err}") from None
        if fit.colliding < MIN_COLLIDING and samples < MAX_FIT_SAMPLES:
            samples *= 4  # a small image: sample it more densely
            continue
        region = EllipsoidRegion(theta0=tuple(fit.theta0), L=fit.L, k=K_MAX)
        bound, why, joint = k_limit(region, model.lower, model.upper, named)
        # Never down to one joint: a region of rank 1 is a slab across joint
        # space, which a reference that crosses it cannot go around.
        if 0.98 * bound > K_MIN or joint is None or np.count_nonzero(fit.joints) <= 2:
            return fit, region, bound, why
        joints = fit.joints.copy()
        joints[joint] = False


def _regions_meet(first: EllipsoidRegion, second: EllipsoidRegion, scale: float) -> bool:
    """Whether the closures of the two regions' {rho <= scale k} meet."""
    from pydrake.geometry.optimization import Hyperellipsoid

    sets = [Hyperellipsoid(r.matrix / (scale * r.k), np.asarray(r.theta0)) for r in (first, second)]
    return bool(sets[0].IntersectsWith(sets[1]))


def check_joint_regions(scenario: Scenario) -> None:
    """The checks of an n-joint run's regions that need no sampling: the
    start and the goal outside every S2, each S2 of the box fit inside the
    joints' box, no reference across a slab, the S2 apart (the coverage is
    check_joint_coverage's). Raises ScenarioError saying what is wrong and
    what to do."""
    model = planning(scenario)
    regions = list(scenario.regions)
    several = len(regions) > 1
    named = {
        "initial.theta": scenario.theta_initial(),
        f"reference.waypoints[{len(scenario.reference.waypoints) - 1}]": np.asarray(
            scenario.reference.waypoints[-1], dtype=float
        ),
    }
    for i, region in enumerate(regions):
        key_k = f"regions[{i}].k" if several else "region.k"
        for key, theta in named.items():
            rho = float(region.rho(theta))
            if rho < region.k:
                raise ScenarioError(
                    key,
                    np.round(theta, 4).tolist(),
                    f"lies inside S2 (rho = {rho:.3f} < k = {region.k:g}), where psi deforms "
                    f"the reference: move it further from the obstacle, or lower {key_k} below "
                    f"{rho:.3f}",
                )
        if is_plane_region(region):
            continue  # S2 is a cylinder across the box: the plane check's instead
        bound, why, _ = k_limit(region, model.lower, model.upper, {})
        if region.k > bound + 1e-9:
            raise ScenarioError(
                key_k, region.k, f"S2 must stay inside the joints' box: {why} allows {bound:.3f}"
            )
        _check_not_crossing_a_slab(scenario, region, key_k.replace(".k", ""))
    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            if _regions_meet(regions[i], regions[j], 1.0):
                raise ScenarioError(
                    "regions",
                    f"regions[{i}] and regions[{j}]",
                    "their S2 meet; each squeeze needs an S2 of its own: lower their k",
                )


def _check_not_crossing_a_slab(scenario: Scenario, region: EllipsoidRegion, key: str) -> None:
    """A region of rank 1 is a slab across joint space (S1 = {|l . w| <= 1}):
    no path goes around it, and D^-1 throws a reference that crosses it from
    one side to the other. Refuses a reference that crosses one."""
    if region.rank != 1:
        return
    path = scenario.path()
    times = np.linspace(path.times[0], path.end_time, 2001)
    side = np.array([region.matrix[0] @ (path.value(t) - np.asarray(region.theta0)) for t in times])
    side = np.concatenate([[region.matrix[0] @ (scenario.theta_initial() - region.theta0)], side])
    if side.min() < 0.0 < side.max():
        raise ScenarioError(
            key,
            "rank 1",
            "S1 is a slab across joint space (it bounds one direction of the joints only), "
            "and the reference crosses it: no path goes around a slab. Give the region "
            "bounds in at least two directions (L of two rows or more)",
        )
