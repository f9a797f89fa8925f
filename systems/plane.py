"""Regions in the reference's plane (docs/reading.md, section 12), as plain functions.

A straight stretch of the reference from theta_a to theta_b, with
e = (theta_b - theta_a) / |theta_b - theta_a| and a unit u with u . e = 0,
lies in the plane Pi = theta_a + span(e, u). A region of rank 2 with
L = A [e; u] (A a 2 x 2 ellipse matrix) and theta0 in Pi squeezes only along
Pi's directions: D maps Pi into Pi, and D^-1 of the stretch stays in Pi. In
the plane's coordinates theta = origin + p e + q u the paper's own 2-D fit
applies: a grid of cells in (p, q), the connected component of colliding cells
that the stretch crosses, the minimum-area ellipse around its cells' corners
grown by one cell, and k kept below every other colliding cell.

Nothing here poses the arm: the grid's cells are measured by the caller's
oracle (swerve.diagrams.plane_fit).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from swerve.systems import fit
from swerve.systems.ellipsoid import EllipsoidRegion


def orthogonal_directions(e, directions, *, least: float = 1e-6) -> list[tuple[int, np.ndarray]]:
    """(i, u) for each direction made orthogonal to the unit vector ``e`` and
    normalised; those nearly parallel to e (a remainder below ``least``) and
    repeats (|u . u'| > 1 - 1e-9) are dropped."""
    e = np.asarray(e, dtype=float)
    out: list[tuple[int, np.ndarray]] = []
    for i, d in enumerate(directions):
        d = np.asarray(d, dtype=float)
        v = d - (d @ e) * e
        norm = float(np.linalg.norm(v))
        if not norm > least:
            continue
        v = v / norm
        if all(abs(float(v @ w)) < 1.0 - 1e-9 for _, w in out):
            out.append((i, v))
    return out


def candidate_directions(e, gradient, *, random: int = 8, seed: int = 0):
    """The candidates for u (docs/reading.md, section 12) as (name, u): the
    clearance's gradient projected off e first, then each joint's axis, then
    ``random`` seeded random directions, all orthogonal to e."""
    n = len(e)
    rng = np.random.default_rng(seed)
    named = [] if gradient is None else [("the clearance's gradient", gradient)]
    named += [(f"joint {j + 1}'s axis", axis) for j, axis in enumerate(np.eye(n))]
    named += [
        (f"random direction {i + 1}", d) for i, d in enumerate(rng.standard_normal((random, n)))
    ]
    return [(named[i][0], u) for i, u in orthogonal_directions(e, [d for _, d in named])]


@dataclasses.dataclass(frozen=True)
class PlaneGrid:
    """A square grid of cells in the plane origin + p e + q u.

    Cell (i, j) has its centre at p = (i - half) h, q = (j - half) h, with
    half = cells // 2: the origin is the centre of cell (half, half), and
    the line q = 0 (the stretch) runs along the cells' centres of column half.
    """

    origin: np.ndarray
    e: np.ndarray
    u: np.ndarray
    h: float
    cells: int

    @property
    def half(self) -> int:
        return self.cells // 2

    def coords(self, index) -> np.ndarray:
        """(p, q) of cell centres (..., 2) from indices (..., 2)."""
        return (np.asarray(index, dtype=float) - self.half) * self.h

    def poses(self, index) -> np.ndarray:
        """The joint-space poses (N x n) of the centres of cells ``index`` (N x 2)."""
        pq = self.coords(np.atleast_2d(index))
        return self.origin + np.outer(pq[:, 0], self.e) + np.outer(pq[:, 1], self.u)

    def to_plane(self, theta) -> np.ndarray:
        """(p, q) of joint-space points (N x n) projected onto the plane."""
        w = np.atleast_2d(np.asarray(theta, dtype=float)) - self.origin
        return np.stack([w @ self.e, w @ self.u], axis=-1)


def corners(grid: PlaneGrid, cells) -> np.ndarray:
    """The four corners (p, q) of each cell of ``cells`` (N x 2 indices), 4N x 2."""
    centre = grid.coords(cells)
    h = 0.5 * grid.h
    return np.vstack([centre + [dp, dq] for dp in (-h, h) for dq in (-h, h)])


def plane_region(grid: PlaneGrid, ellipse: fit.Ellipse, k: float) -> EllipsoidRegion:
    """The rank-2 region of the plane ellipse (in (p, q)): theta0 = origin +
    p0 e + q0 u, L = diag(1/a, 1/b) R(-phi0) [e; u]."""
    theta0 = grid.origin + ellipse.theta0[0] * grid.e + ellipse.theta0[1] * grid.u
    L = ellipse_matrix(ellipse) @ np.vstack([grid.e, grid.u])
    return EllipsoidRegion(theta0=tuple(theta0), L=L, k=k)


def plane_basis(region: EllipsoidRegion) -> np.ndarray:
    """An orthonormal basis (n x 2) of a rank-2 region's plane directions (L's row space)."""
    q, _ = np.linalg.qr(region.matrix.T)
    return q[:, :2]


PLANE_RANK = 2
"""A plane region's rank: its S1 bounds the two directions of a plane."""


def is_plane_region(region) -> bool:
    """Whether a region is a plane region: of rank 2 in more than two joints.
    Its S1 is an elliptic cylinder across the joints' box, so the box's
    coverage cannot hold; it is checked in its plane instead, and its
    guarantee is for references in that plane."""
    return region.rank == PLANE_RANK < len(region.theta0)


def guarantee(regions) -> str:
    """What regions were checked for: "references in the plane" where one is
    a plane region, else "every reference"."""
    plane = any(is_plane_region(r) for r in regions)
    return "references in the plane" if plane else "every reference"


def segment_rho_min(region: EllipsoidRegion, a, b) -> float:
    """The least rho on the segment from a to b, exactly (rho^2 is a
    quadratic in the segment's parameter)."""
    u = region.matrix @ (np.asarray(a, dtype=float) - np.asarray(region.theta0))
    v = region.matrix @ (np.asarray(b, dtype=float) - np.asarray(a, dtype=float))
    s = 0.0 if not v @ v > 0 else float(np.clip(-(u @ v) / (v @ v), 0.0, 1.0))
    return float(np.linalg.norm(u + s * v))


def ellipse_matrix(ellipse: fit.Ellipse) -> np.ndarray:
    """A of a plane ellipse: rho = |A (x - theta0)| in (p, q)."""
    c, s = math.cos(ellipse.phi0), math.sin(ellipse.phi0)
    return np.diag([1.0 / ellipse.a, 1.0 / ellipse.b]) @ np.array([[c, s], [-s, c]])


def off_line(ellipse: fit.Ellipse, p_range, least: float) -> fit.Ellipse:
    """The ellipse (in (p, q)) whose centre the stretch (q = 0, p in p_range)
    passes at rho >= ``least``: itself where it does, else moved off the
    stretch along q (to the side its centre is on) and grown to hold itself.
    Moved by d, it holds its old self grown by f = 1 + |A d|: for x with
    |A (x - c)| <= 1, |A (x - c - d)| <= 1 + |A d|."""
    ends = [(float(p_range[0]), 0.0), (float(p_range[1]), 0.0)]

    def passes(e: fit.Ellipse) -> float:
        region = EllipsoidRegion(theta0=e.theta0, L=ellipse_matrix(e))
        return segment_rho_min(region, *ends)

    if passes(ellipse) >= least:
        return ellipse
    A = ellipse_matrix(ellipse)
    side = 1.0 if ellipse.theta0[1] >= 0 else -1.0

    def moved(d: float) -> fit.Ellipse:
        f = 1.0 + float(np.linalg.norm(A @ np.array([0.0, side * d])))
        c = (ellipse.theta0[0], ellipse.theta0[1] + side * d)
        return fit.Ellipse(c, f * ellipse.a, f * ellipse.b, ellipse.phi0)

    lo, hi = 0.0, min(ellipse.a, ellipse.b)
    while passes(moved(hi)) < least:
        lo, hi = hi, 2.0 * hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if passes(moved(mid)) < least else (lo, mid)
    return moved(hi)


def rho_of_points(region: EllipsoidRegion, theta) -> np.ndarray:
    """rho of joint-space points (N x n), vectorised."""
    w = np.atleast_2d(np.asarray(theta, dtype=float)) - np.asarray(region.theta0)
    return np.linalg.norm(w @ region.matrix.T, axis=-1)


def line_room(colliding, ends, least: float) -> tuple[float, float] | None:
    """A necessary condition on every plane through a stretch, from the
    stretch alone. Its colliding points (positions ``colliding`` along the
    line) must all lie in S1, so S1's chord on the line holds their hull
    [p1, p2]; an end x of the reference on the line (the start, the goal)
    needs rho(x) >= ``least``, and rho >= |x - f| / h along a chord of centre
    f and half-length h, which is best at f = (p1 + p2) / 2, h = (p2 - p1) / 2.
    Returns None where every end has that room, else (the end's |x - c| / h,
    its position) for the first that has not."""
    p1, p2 = float(np.min(colliding)), float(np.max(colliding))
    c, w = 0.5 * (p1 + p2), 0.5 * (p2 - p1)
    for x in ends:
        if w > 0 and abs(float(x) - c) < least * w:
            return abs(float(x) - c) / w, float(x)
    return None


def k_in_plane(region: EllipsoidRegion, grid: PlaneGrid, forbidden, named: dict, k_max: float):
    """(k, why): the largest k <= k_max keeping every ``forbidden`` cell
    (a dict: what the cells are -> their N x 2 indices; all four corners of
    each), every named joint-space point and the grid's edge outside S2."""
    bounds = {f"k <= {k_max:g}": k_max}
    for what, cells in forbidden.items():
        if len(cells):
            pq = corners(grid, cells)
            theta = grid.origin + np.outer(pq[:, 0], grid.e) + np.outer(pq[:, 1], grid.u)
            bounds[what] = float(rho_of_points(region, theta).min())
    for name, theta in named.items():
        bounds[name] = fit.K_OUTSIDE_MARGIN * float(rho_of_points(region, theta)[0])
    # S2's boundary in (p, q) is c + k d, d S1's boundary about theta0's c.
    edge = (grid.half + 0.5) * grid.h
    phi = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    basis = np.vstack([grid.e, grid.u])
    d = ring @ np.linalg.pinv(region.matrix).T @ basis.T
    c = grid.to_plane(region.theta0)[0]
    with np.errstate(divide="ignore"):
        room = (edge - np.sign(d) * c) / np.abs(d)
    bounds["the plane's window"] = float(room[np.abs(d) > 1e-12].min())
    why = min(bounds, key=bounds.get)
    return bounds[why], why
