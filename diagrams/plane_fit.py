"""Regions in the reference's plane: fitted on a grid of the plane, and checked
before a run (docs/reading.md, section 12).

For an obstacle in the middle of an arm's reach the poses that collide form a
thick surface across the joints' box, and the box fit's ellipsoid
(swerve.diagrams.joint_fit) fills the box. A reference needs less: the arm
follows D^-1(theta_r), so the deformed reference must be clear, not every
reference. Each straight stretch of the reference that hits an obstacle gets a
region of rank 2 in a plane through the stretch, fitted as the paper's 2-D
region is (swerve.systems.plane has the math):

- the candidates for the plane's second direction u: the clearance's gradient
  at the stretch's deepest pose, each joint's axis, and seeded random ones,
  all orthogonal to the stretch;
- per candidate, the component of colliding cells that the stretch crosses,
  found by flooding the plane's grid from the stretch (a cell collides within
  the margin), the minimum-area ellipse around its cells' corners grown by a
  cell, and k below every other colliding cell, every cell past a joint limit,
  the start, the goal and the grid's window;
- of the candidates whose deformed reference clears the obstacles by the
  margin (SceneGraph, at dense samples) inside the joints' limits, the one
  with the least excursion max_t |D^-1(theta_r) - theta_r|.

The guarantee is for references in the plane, the scenario's own among them.
Every run of a plane region is checked again (check_plane_regions).
"""

from __future__ import annotations

import dataclasses
import time
from typing import ClassVar

import numpy as np

from swerve.diagrams.fit_cache import cached_or_refused, fit_file_key, read_cache, write_cache
from swerve.diagrams.fit_record import FitRecord
from swerve.diagrams.joint_fit import kept_apart, region_toml
from swerve.diagrams.plane_checks import (
    PLANE_CELL,
    PLANE_MARGIN,
    check_plane_regions,
    clearances,
    deformed_clearance,
    dense_times,
    plane_margin,
)
from swerve.diagrams.planning import (
    collisions,
    position_limits,
)
from swerve.diagrams.scenario import Scenario
from swerve.systems import fit, plane
from swerve.systems.checks import ScenarioError
from swerve.systems.composition import Transform
from swerve.systems.ellipsoid import EllipsoidRegion
from swerve.systems.fit import K_MAX, K_MIN

PLANE_CELLS = 201
"""The plane grid's cells per side: a window of +-5 rad about the stretch's
deepest pose."""

RANDOM_CANDIDATES = 8
"""Seeded random candidates for u, beside the gradient and the joint axes."""

MORE_CANDIDATES = 32
"""Seeded random candidates for u tried after those, where none of them
certifies a region (the same stream: the first RANDOM_CANDIDATES are the
ones tried first)."""

OFF_LINE = 0.05
"""The least rho at which the stretch passes theta0 (5 % of S1's size): D^-1
takes each pose of the stretch out along its own direction from theta0, so
on the stretch's line that direction flips at theta0 and the deformed
reference jumps across S1; just off it, the deformed reference goes around
S1 on the stretch's side (the time scalings slow the reference there), but
at rho just above 1, where the arm's tracking error reaches S1's boundary (a
stretch 0.0005 from theta0 ran the arm onto it). Where the fitted ellipse's
centre is closer, the ellipse is moved off the stretch and grown to hold
itself (plane.off_line): an obstacle centred on the reference's path, the
common case, has its centre on the stretch."""


@dataclasses.dataclass(frozen=True)
class PlaneRegionFit(FitRecord):
    """One plane region and the figures its fit reports.

    Attributes:
        region: the EllipsoidRegion of rank 2 (theta0, L, k).
        k_bound: what limits k.
        e, u: the plane's directions (the stretch's, and the chosen one).
        candidate: which candidate u is ("the clearance's gradient", "joint 3's axis", ...).
        cells: the colliding cells of the component fitted.
        clearance: the deformed reference's least clearance, m (certified
            at dense samples).
        excursion: max_t |D^-1(theta_r) - theta_r|, rad.
        tried, passed: the candidates tried, and those that passed.
        obstacles: the obstacles it covers; segment: the reference's segment.
        margin: the clearance counted as collision, m; wall_s: the fit's time.
    """

    region: EllipsoidRegion
    k_bound: str
    e: tuple
    u: tuple
    candidate: str
    cells: int
    clearance: float
    excursion: float
    tried: int
    passed: int
    obstacles: tuple
    segment: int
    margin: float
    wall_s: float
    instead_of: str = ""  # why the box fit did not serve, where fit = true tried it first
    kind: ClassVar[str] = "plane"

    def toml(self, table: str = "[region]") -> str:
        """The region as a scenario file's table (9 digits: the plane check is
        exact to a cell)."""
        return region_toml(self.region, table, digits=9, k_digits=6)

    def notes(self, which: str = "") -> str:
        e = ", ".join(f"{v:.3f}" for v in self.e)
        u = ", ".join(f"{v:.3f}" for v in self.u)
        box = f"# the box fit does not serve: {self.instead_of}\n" if self.instead_of else ""
        return box + (
            f"# {which}plane fit: the plane through "
            f"segment {self.segment + 1} of the reference,\n#   e = [{e}],\n#   u = [{u}] "
            f"({self.candidate}; {self.passed} of {self.tried} candidates passed);\n"
            f"# {self.cells} colliding cells of {PLANE_CELL:g} rad (margin {self.margin:g} m); "
            f"k = {self.region.k:.4f}, limited by {self.k_bound};\n"
            f"# the deformed reference clears the obstacles by {1000 * self.clearance:.1f} mm "
            f"(excursion {self.excursion:.3f} rad); fitted in {self.wall_s:.1f} s.\n"
            "# The guarantee holds for references in this plane (the scenario's own): not for "
            "every reference.\n"
        )

    def as_dict(self) -> dict:
        return {
            "kind": "plane",
            "theta0": list(self.region.theta0),
            "L": [list(r) for r in self.region.L],
            "k": self.region.k,
            "k_bound": self.k_bound,
            "e": list(self.e),
            "u": list(self.u),
            "candidate": self.candidate,
            "cells": self.cells,
            "clearance_m": self.clearance,
            "excursion_rad": self.excursion,
            "candidates_tried": self.tried,
            "candidates_passed": self.passed,
            "obstacles": list(self.obstacles),
            "segment": self.segment + 1,  # counted from 1, as the messages count it
            "margin": self.margin,
            "fit_wall_s": self.wall_s,
            "guarantee": "references in the plane",
        }


def colliding_segments(scenario: Scenario, index: int, margin: float) -> list[int]:
    """The reference's segments that come within ``margin`` of obstacle ``index``."""
    oracle = collisions(scenario, margin, obstacle=index)
    waypoints = np.asarray(scenario.reference.waypoints, dtype=float)
    out = []
    for i, (a, b) in enumerate(zip(waypoints, waypoints[1:], strict=False)):
        if np.linalg.norm(b - a) == 0.0:
            continue
        m = max(2, int(np.abs(b - a).max() / 0.01) + 1)
        if oracle(a + np.outer(np.linspace(0.0, 1.0, m), b - a))[0].any():
            out.append(i)
    return out


def _named(scenario: Scenario) -> dict:
    return {
        "the initial state": scenario.theta_initial(),
        "the final waypoint": np.asarray(scenario.reference.waypoints[-1], dtype=float),
    }


def fit_plane_regions(scenario: Scenario, *, margin: float | None = None, k=None):
    """One plane region per colliding stretch of the reference (see the
    module), their k lowered together where two S2 meet. Raises
    ScenarioError naming what failed for each candidate plane and what the
    user can change."""
    margin = plane_margin(scenario) if margin is None else max(margin, PLANE_MARGIN)
    key = fit_file_key(scenario, "plane", margin, k, scenario.fit.fit_seed, PLANE_SETTINGS)
    cached = _read_cached(scenario, key)
    if cached is not None:
        return cached
    fits = cached_or_refused(key, lambda: _fit_plane_regions(scenario, margin, k))
    _write_cached(key, fits)
    return fits


PLANE_SETTINGS = (
    "v3",
    PLANE_CELL,
    PLANE_CELLS,
    RANDOM_CANDIDATES,
    MORE_CANDIDATES,
    OFF_LINE,
    K_MAX,
    K_MIN,
)
"""Part of a cached plane fit's key: the record's version and the fit's constants."""


def _read_cached(scenario: Scenario, key: str):
    """The cached plane fits of this key, or None when there are none or they
    are not sound: malformed, or failing the run's own plane check (a cache
    is a copy of a fit, never trusted more than a fresh one)."""
    try:
        fits = [_from_dict(d) for d in read_cache(key)]
        if not fits:
            return None
        check_plane_regions(scenario.replace(regions=[f.region for f in fits]))
        return fits
    except (OSError, ValueError, KeyError, TypeError, AttributeError, ScenarioError):
        return None


def _from_dict(d: dict) -> PlaneRegionFit:
    region = EllipsoidRegion(theta0=tuple(d["theta0"]), L=d["L"], k=d["k"])
    if not plane.is_plane_region(region):
        raise ValueError("not a plane region")
    return PlaneRegionFit(
        region, str(d["k_bound"]), tuple(d["e"]), tuple(d["u"]), str(d["candidate"]),
        int(d["cells"]), float(d["clearance_m"]), float(d["excursion_rad"]),
        int(d["candidates_tried"]), int(d["candidates_passed"]), tuple(d["obstacles"]),
        int(d["segment"]) - 1, float(d["margin"]), float(d["fit_wall_s"]),
    )  # fmt: skip


def _write_cached(key: str, fits) -> None:
    write_cache(key, [f.as_dict() for f in fits])


def _fit_plane_regions(scenario: Scenario, margin: float, k):
    check_waypoints_clear(scenario, margin)
    fits = []
    for index in range(len(scenario.obstacles)):
        segments = colliding_segments(scenario, index, margin)
        for segment in segments:
            fits.append(_fit_segment(scenario, index, segment, margin, k))
    if not fits:
        raise ScenarioError(
            "region.fit",
            "plane",
            f"the reference comes within {margin:g} m of no obstacle: a plane region is fitted "
            "to a stretch of the reference that hits one, and there is nothing to avoid; give a "
            "region away from the reference by hand (theta0 and semi_axes), or move the "
            "obstacle into its way",
        )
    return kept_apart(fits) if k is None and len(fits) > 1 else fits


def check_waypoints_clear(scenario: Scenario, margin: float) -> None:
    """The start and every waypoint clear of the obstacles by the margin: a
    plane region squeezes the stretches between them, whose ends it leaves
    where they are (or, in S2, moves off S1 only)."""
    points = {"initial.theta": scenario.theta_initial()}
    for i, w in enumerate(scenario.reference.waypoints):
        points[f"reference.waypoints[{i}]"] = np.asarray(w, dtype=float)
    hits = collisions(scenario, margin)(np.asarray(list(points.values())))[0]
    for (key, theta), hit in zip(points.items(), hits, strict=True):
        if hit:
            raise ScenarioError(
                key,
                np.round(theta, 4).tolist(),
                f"the arm there comes within {1000 * margin:g} mm of an obstacle (the plane "
                "fit's margin): a plane region deforms the stretches between clear waypoints; "
                "move the waypoint clear of the obstacles",
            )


def _stretch_origin(scenario, index, a, b, margin):
    """(the stretch's deepest pose, the clearance's gradient there, the
    positions along the stretch, rad from a, of its samples within the margin)."""
    measure = clearances(scenario, obstacle=index, reach=max(1.0, 10 * margin))
    s = np.linspace(0.0, 1.0, max(21, int(np.abs(b - a).max() / 0.01) + 1))
    points = a + np.outer(s, b - a)
    d = measure(points)
    deepest = points[int(np.argmin(d))]
    step = 1e-4
    n = len(a)
    probes = np.vstack([deepest + step * np.eye(n), deepest - step * np.eye(n)])
    values = measure(probes)
    colliding = s[d < margin] * np.linalg.norm(b - a)
    return deepest, (values[:n] - values[n:]) / (2 * step), colliding


def _check_line_room(scenario, index, segment, a, b, colliding, k) -> None:
    """Refuses a stretch that no plane can serve (plane.line_room): the start
    or the goal on its line too close to its colliding part."""
    e = (b - a) / np.linalg.norm(b - a)
    least = K_MIN / (0.98 * fit.K_OUTSIDE_MARGIN) if k is None else float(k)
    ends = []
    for theta in _named(scenario).values():
        w = theta - a
        if np.linalg.norm(w - (w @ e) * e) < 1e-9:
            ends.append(float(w @ e))
    short = plane.line_room(colliding, ends, least) if len(colliding) else None
    if short is not None:
        ratio, x = short
        raise ScenarioError(
            "region.fit",
            "plane",
            f"no plane can serve segment {segment + 1} of the reference for obstacle {index}: "
            f"it collides over {np.ptp(colliding):.3f} rad of its {np.linalg.norm(b - a):.3f} "
            f"rad, and its end {x:.3f} rad along it lies {ratio:.2f} half-lengths of that "
            f"part from its centre, where S1 must hold the part and S2 (k > {K_MIN:g}) leave "
            f"the end out ({least:.2f} needed): lengthen the reference past the obstacle",
        )


def _fit_segment(scenario: Scenario, index: int, segment: int, margin: float, k):
    """The plane region of one colliding segment: each candidate u tried, the
    passing one of least excursion kept."""
    start = time.perf_counter()
    waypoints = np.asarray(scenario.reference.waypoints, dtype=float)
    a, b = waypoints[segment], waypoints[segment + 1]
    e = (b - a) / np.linalg.norm(b - a)
    origin, gradient, colliding = _stretch_origin(scenario, index, a, b, margin)
    _check_line_room(scenario, index, segment, a, b, colliding, k)
    usable = gradient if np.linalg.norm(gradient) > 0 else None
    seed = scenario.fit.fit_seed
    candidates = plane.candidate_directions(e, usable, random=RANDOM_CANDIDATES, seed=seed)
    first = len(candidates)  # the gradient, the axes, RANDOM_CANDIDATES; then the rest of
    more = plane.candidate_directions(  # the same stream
        e, usable, random=RANDOM_CANDIDATES + MORE_CANDIDATES, seed=seed
    )
    names = {name for name, _ in candidates}
    candidates += [(name, u) for name, u in more if name not in names]
    oracle = collisions(scenario, margin, obstacle=index)
    reasons: dict = {}
    for done, batch in ((first, candidates[:first]), (len(candidates), candidates[first:])):
        found = _best_plane(scenario, oracle, origin, e, a, b, k, batch, margin, reasons)
        if found is not None:
            region, why, cells, excursion, clearance, u, name, passed = found
            return PlaneRegionFit(
                region, why, tuple(e), tuple(u), name, cells, clearance, excursion,
                done, passed, (index,), segment, margin, time.perf_counter() - start,
            )  # fmt: skip
    raise _refusal(index, segment, len(candidates), reasons)


def _best_plane(scenario, oracle, origin, e, a, b, k, candidates, margin, reasons):
    """The passing candidate plane of least excursion whose deformed
    reference clears the margin: (region, why, cells, excursion, clearance,
    u, name, how many passed), or None; ``reasons`` counts the refusals."""
    tried = []
    for name, u in candidates:
        grid = plane.PlaneGrid(origin, e, u, PLANE_CELL, PLANE_CELLS)
        result = _try_plane(scenario, grid, oracle, a, b, k)
        if isinstance(result, str):
            reasons[result] = reasons.get(result, 0) + 1
            continue
        tried.append((result, u, name))
    passing = sorted(tried, key=lambda t: t[0][3])
    for (region, why, cells, excursion), u, name in passing:
        clearance = deformed_clearance(scenario, [region], margin, everywhere=False)
        if clearance[0] < margin:
            why_not = "the deformed reference comes within the margin"
            reasons[why_not] = reasons.get(why_not, 0) + 1
            continue
        return region, why, cells, excursion, clearance[0], u, name, len(passing)
    return None


def _refusal(index, segment, count, reasons) -> ScenarioError:
    summary = "; ".join(f"{n} x {why}" for why, n in sorted(reasons.items(), key=lambda r: -r[1]))
    return ScenarioError(
        "region.fit",
        "plane",
        f"no plane through segment {segment + 1} of the reference certifies a region for "
        f"obstacle {index} ({count} candidate planes: {summary}): move the reference's stretch "
        "away from the obstacle's middle, use a smaller obstacle, or lower region.margin",
    )


def _try_plane(scenario, grid, oracle, a, b, k_given):
    """(region, k bound, cells, excursion) in one candidate plane, or the
    reason it fails (a string)."""
    lower, upper = position_limits(scenario)
    state = np.full((grid.cells, grid.cells), -1, dtype=np.int8)  # -1 unknown, 0 free, 1 hit
    p_range = grid.to_plane(np.vstack([a, b]))[:, 0]
    seeds = _stretch_cells(grid, p_range)
    _measure(state, grid, oracle, seeds, lower, upper)
    component = _flood(
        state, grid, oracle, [c for c in seeds if state[tuple(c)] == 1], lower, upper
    )
    if component is None:
        return "the obstacle's cells reach the plane's window"
    if not len(component):
        return "the stretch crosses no colliding cell of the plane"
    ellipse = fit.fit_ellipse(plane.corners(grid, component), grow=grid.h)
    ellipse = plane.off_line(ellipse, p_range, OFF_LINE)
    region = plane.plane_region(grid, ellipse, K_MAX)
    _measure_near(state, grid, oracle, region, lower, upper)
    inside = np.zeros_like(state, dtype=bool)
    inside[tuple(component.T)] = True
    forbidden = {
        "the plane's other colliding cells": np.argwhere((state == 1) & ~inside),
        "the plane's cells past a joint limit": np.argwhere(state == 2),
    }
    bound, why = plane.k_in_plane(region, grid, forbidden, _named(scenario), K_MAX)
    chosen = 0.98 * bound if k_given is None else float(k_given)
    if not chosen > K_MIN:
        return f"no k > {K_MIN:g} ({why} allows {bound:.3f})"
    region = dataclasses.replace(region, k=chosen)
    excursion = _excursion(scenario, region)
    if excursion is None:
        return "the deformed reference leaves the joints' limits"
    return region, why if k_given is None else "region.k (given)", len(component), excursion


def _stretch_cells(grid, p_range) -> np.ndarray:
    lo, hi = sorted(p_range)
    i = np.arange(grid.cells)
    p = grid.coords(np.stack([i, i], axis=-1))[:, 0]
    on = i[(p >= lo - grid.h) & (p <= hi + grid.h)]
    return np.stack([on, np.full_like(on, grid.half)], axis=-1)


def _measure(state, grid, oracle, cells, lower, upper) -> None:
    """Fills ``state`` for ``cells``: 1 colliding, 0 free, 2 past a joint limit."""
    cells = np.array([c for c in np.atleast_2d(cells) if state[tuple(c)] == -1], dtype=int)
    if not len(cells):
        return
    poses = grid.poses(cells)
    out = np.any((poses < lower) | (poses > upper), axis=1)
    state[tuple(cells[out].T)] = 2
    if (~out).any():
        mask = oracle(poses[~out])[0]
        state[tuple(cells[~out].T)] = mask.astype(np.int8)


def _flood(state, grid, oracle, seeds, lower, upper):
    """The 8-connected component of colliding cells holding ``seeds`` (N x 2),
    or None when it reaches the grid's border."""
    if not len(seeds):
        return np.zeros((0, 2), dtype=int)
    seen = {tuple(c) for c in seeds}
    frontier = list(seen)
    last = grid.cells - 1
    while frontier:
        if any(i in (0, last) or j in (0, last) for i, j in frontier):
            return None
        around = {
            (i + di, j + dj) for i, j in frontier for di in (-1, 0, 1) for dj in (-1, 0, 1)
        } - seen
        around = np.array(sorted(around), dtype=int)
        _measure(state, grid, oracle, around, lower, upper)
        frontier = [tuple(c) for c in around if state[tuple(c)] == 1]
        seen.update(frontier)
    return np.array(sorted(seen), dtype=int)


def _measure_near(state, grid, oracle, region, lower, upper) -> None:
    """Measures every cell whose centre lies within K_MAX of theta0 in rho (S2
    at its largest), plus a cell: where k's other cells can be."""
    i = np.arange(grid.cells)
    cells = np.stack(np.meshgrid(i, i, indexing="ij"), axis=-1).reshape(-1, 2)
    rho = plane.rho_of_points(region, grid.poses(cells))
    reach = K_MAX + 2 * grid.h * np.linalg.norm(region.matrix, 2)
    _measure(state, grid, oracle, cells[rho < reach], lower, upper)


def _excursion(scenario: Scenario, region: EllipsoidRegion) -> float | None:
    """max_t |D^-1(theta_r) - theta_r| of one region, or None when the deformed
    reference leaves the joints' limits."""
    lower, upper = position_limits(scenario)
    path = scenario.path()
    transform = Transform([region], "identity")
    worst = 0.0
    for t in dense_times(scenario):
        theta_r = np.asarray(path.value(t), dtype=float)
        if region.rho(theta_r) >= region.k:
            continue
        theta = transform.inverse(theta_r)
        if np.any(theta < lower - 1e-9) or np.any(theta > upper + 1e-9):
            return None
        worst = max(worst, float(np.linalg.norm(theta - theta_r)))
    return worst
