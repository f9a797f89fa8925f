"""The region fitted from geometry (docs/reading.md, section 8), as plain functions.

From a boolean grid of colliding configurations on the joint-space torus:

1. ``torus_components``: its connected components, with wrap-around neighbours
   (8-connected, scipy.ndimage.label plus a union across the seams).
2. ``unwrap_component``: a component's points unwrapped about itself, or None
   when it wraps around the torus (no region star-shaped about one theta0 can
   cover it: the method does not apply).
3. ``fit_ellipse``: the minimum-area ellipse enclosing the points' convex hull
   (Drake's Hyperellipsoid.MinimumVolumeCircumscribedEllipsoid, given the hull's
   vertices), grown by one grid cell: theta0, a >= b, phi0 in (-pi/2, pi/2].
4. ``choose_k``: the largest k <= 2 with S2 inside the 2 pi square about theta0
   and the initial state and the final waypoint outside S2, and what bound it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

K_MAX = 2.0
"""The largest k any fit chooses (the paper's)."""

K_MIN = 1.2
"""The smallest k any fit accepts (the torus, the box and the plane fits, a
k given or chosen), and the smallest to which keep_apart lowers a k to keep
two S2 apart. Near k = 1, nu is steep at the
boundary of S1: d nu / d r there is 1 + a2^2, 6.4 at k = 2, 37 at k = 1.2 and
300 at k = 1.1, so the tracking error in x and the torques near S1 grow with
it. (A region given by hand needs only k > 1, the paper's rule.)"""

COVERAGE_MIN = 0.99
"""The share of the colliding configurations S1 must cover (docs/reading.md,
section 8; the paper's hand fit covers 99.6 %): on the torus grid of two
joints, the share itself; in n joints, its one-sided 95 % lower confidence
bound on an independent sample."""

K_OUTSIDE_MARGIN = 0.95
"""Start and goal must lie beyond k mu / this: S2 stays 5 % short of them."""


def torus_components(colliding: np.ndarray) -> tuple[np.ndarray, int]:
    """Labels (0: free, 1..m) of the 8-connected components of an N x N
    boolean grid on the torus (row and column indices wrap)."""
    from scipy import ndimage

    labels, count = ndimage.label(colliding, structure=np.ones((3, 3), dtype=int))
    parent = list(range(count + 1))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def union(a, b):
        if a and b:
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)

    n0, n1 = labels.shape
    for shift in (-1, 0, 1):  # the seams, with their diagonal neighbours
        for j in range(n1):
            union(labels[0, j], labels[n0 - 1, (j + shift) % n1])
        for i in range(n0):
            union(labels[i, 0], labels[(i + shift) % n0, n1 - 1])
    roots = sorted({find(i) for i in range(1, count + 1)})
    renumber = {r: k + 1 for k, r in enumerate(roots)}
    lookup = np.array([0] + [renumber[find(i)] for i in range(1, count + 1)])
    return lookup[labels], len(roots)


def unwrap_component(labels: np.ndarray, label: int) -> np.ndarray | None:
    """The cells of one component as unwrapped (i, j) indices (they may leave
    0..N-1), so that neighbours stay neighbours; None if it wraps around the
    torus (a cell reached twice with different 2 pi offsets)."""
    n0, n1 = labels.shape
    cells = np.argwhere(labels == label)
    if len(cells) == 0:
        return np.zeros((0, 2), dtype=int)
    offset = {}
    start = (int(cells[0][0]), int(cells[0][1]))
    offset[start] = (0, 0)
    stack = [start]
    while stack:
        i, j = stack.pop()
        oi, oj = offset[(i, j)]
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                ui, uj = i + di + oi * n0, j + dj + oj * n1  # unwrapped neighbour
                ci, cj = ui % n0, uj % n1
                if labels[ci, cj] != label:
                    continue
                o = ((ui - ci) // n0, (uj - cj) // n1)
                if (ci, cj) not in offset:
                    offset[(ci, cj)] = o
                    stack.append((ci, cj))
                elif offset[(ci, cj)] != o:
                    return None
    return np.array([(i + oi * n0, j + oj * n1) for (i, j), (oi, oj) in offset.items()])


@dataclasses.dataclass(frozen=True)
class Ellipse:
    theta0: tuple[float, float]
    a: float
    b: float
    phi0: float


def fit_ellipse(points: np.ndarray, grow: float) -> Ellipse:
    """The minimum-area ellipse enclosing ``points`` (k x 2, rad), each
    semi-axis grown by ``grow`` (rad): theta0, a >= b, phi0 in (-pi/2, pi/2]."""
    from pydrake.geometry.optimization import Hyperellipsoid
    from scipy.spatial import ConvexHull

    points = np.asarray(points, dtype=float)
    if len(points) < 3:
        raise ValueError(f"fitting an ellipse needs at least 3 points, got {len(points)}")
    vertices = points[ConvexHull(points).vertices]
    ellipsoid = Hyperellipsoid.MinimumVolumeCircumscribedEllipsoid(vertices.T)
    A, center = ellipsoid.A(), ellipsoid.center()
    # {x : |A (x - c)| <= 1}: the semi-axes are 1 / sqrt of the eigenvalues of A'A.
    eigenvalues, eigenvectors = np.linalg.eigh(A.T @ A)
    axes = 1.0 / np.sqrt(eigenvalues)  # eigh sorts ascending: axes[0] is the major one
    major = eigenvectors[:, 0]
    phi0 = math.atan2(major[1], major[0])
    if phi0 <= -math.pi / 2:
        phi0 += math.pi
    elif phi0 > math.pi / 2:
        phi0 -= math.pi
    return Ellipse(
        (float(center[0]), float(center[1])), float(axes[0] + grow), float(axes[1] + grow), phi0
    )


def polar_about(ellipse, points, *, wrapped: bool = True):
    """(phi, r) of ``points`` (..., 2) about the ellipse's theta0, each point's
    2 pi copy nearest theta0 when ``wrapped`` (joint angles are periodic),
    the point itself in the plane of theta otherwise."""
    d = np.asarray(points, dtype=float) - np.asarray(ellipse.theta0)
    if wrapped:
        d = (d + math.pi) % (2 * math.pi) - math.pi
    return np.arctan2(d[..., 1], d[..., 0]), np.hypot(d[..., 0], d[..., 1])


def inside(ellipse, points, *, wrapped: bool = True, scale: float = 1.0) -> np.ndarray:
    """Whether each point lies in the ellipse (r <= scale mu(phi)); scale k
    asks for S2 instead of S1. See polar_about for ``wrapped``."""
    phi, r = polar_about(ellipse, points, wrapped=wrapped)
    return r <= scale * mu_of(ellipse, phi)


def shape_of(ellipse) -> tuple[float, float, float]:
    """(a, b, phi0) of an Ellipse, or of a region that is an ellipse in two
    joints (EllipsoidRegion.ellipse, however the region was given)."""
    if not hasattr(ellipse, "ellipse"):
        return ellipse.a, ellipse.b, ellipse.phi0  # an Ellipse
    if ellipse.ellipse is None:
        raise ValueError(f"the region is not an ellipse in two joints: {ellipse!r}")
    return ellipse.ellipse


def mu_of(ellipse, phi):
    """mu(phi) of (35) for an ellipse, or a region that is one (shape_of),
    vectorised over phi."""
    a, b, phi0 = shape_of(ellipse)
    d = np.asarray(phi) - phi0
    return a * b / np.sqrt((a * np.sin(d)) ** 2 + (b * np.cos(d)) ** 2)


def k_square_limit(ellipse, samples: int = 3600) -> float:
    """The largest k with k mu(phi) (cos phi, sin phi) inside (-pi, pi)^2 for
    every phi: S2 does not meet its own 2 pi copies."""
    phi = np.linspace(-math.pi, math.pi, samples, endpoint=False)
    reach = mu_of(ellipse, phi) * np.maximum(np.abs(np.cos(phi)), np.abs(np.sin(phi)))
    return float(math.pi / reach.max())


def k_outside_limit(ellipse, theta) -> float:
    """The largest k that keeps ``theta`` outside S2 with K_OUTSIDE_MARGIN,
    the nearest 2 pi copy of theta counted (angles compare modulo 2 pi)."""
    phi, r = polar_about(ellipse, theta)
    if r == 0.0:
        return 0.0
    return K_OUTSIDE_MARGIN * float(r) / float(mu_of(ellipse, phi))


def choose_k(ellipse, named_points: dict, k_max: float = K_MAX) -> tuple[float, str]:
    """The largest k <= k_max that keeps S2 inside its 2 pi square and every
    named point (e.g. the initial state, the final waypoint) outside S2, and
    what bound it ("the default k <= 2", "the 2 pi square", or the point's
    name). k <= K_MIN means no region fits; the caller refuses it."""
    # 0.1 % inside the square's limit: S2's closure stays off its copies.
    bounds = {
        f"the default k <= {k_max:g}": k_max,
        "the 2 pi square": 0.999 * k_square_limit(ellipse),
    }
    for name, theta in named_points.items():
        bounds[name] = k_outside_limit(ellipse, theta)
    name = min(bounds, key=bounds.get)
    return bounds[name], name


def hyperellipsoid(ellipse, scale: float = 1.0, shift=(0.0, 0.0)):
    """The ellipse grown by ``scale`` about its theta0 (scale k: S2's
    closure), moved by ``shift``, as Drake's Hyperellipsoid
    {x : |A (x - c)| <= 1}."""
    from pydrake.geometry.optimization import Hyperellipsoid

    a, b, phi0 = shape_of(ellipse)
    c, s = math.cos(phi0), math.sin(phi0)
    A = np.diag([1.0 / (scale * a), 1.0 / (scale * b)]) @ np.array([[c, s], [-s, c]])
    return Hyperellipsoid(A, np.asarray(ellipse.theta0, dtype=float) + np.asarray(shift))


def overlap(first, k_first: float, second, k_second: float) -> bool:
    """Whether the closed ellipses k_first S1 and k_second S1' (e.g. two S2
    closures) meet, on the torus: the second's 2 pi copies counted. Exact up
    to the solver's tolerance (Drake's ConvexSet.IntersectsWith)."""
    reach = k_first * max(shape_of(first)[:2]) + k_second * max(shape_of(second)[:2])
    a = hyperellipsoid(first, k_first)
    offset = np.asarray(second.theta0) - np.asarray(first.theta0)
    for n1 in (-1, 0, 1):
        for n2 in (-1, 0, 1):
            shift = 2 * math.pi * np.array([n1, n2])
            if np.linalg.norm(offset + shift) > reach:
                continue  # their bounding discs are apart
            if a.IntersectsWith(hyperellipsoid(second, k_second, shift)):
                return True
    return False


SEPARATION_STEPS = 8
"""Bisection steps of separate_k: k found to within 0.4 % of its range."""


def separate_k(ellipses, ks, k_min: float = K_MIN):
    """k per region of the torus so that the S2 closures are pairwise
    disjoint, 2 pi copies counted (docs/reading.md, section 9): the rule of
    keep_apart with overlap as what meets."""
    return keep_apart(ks, lambda i, j, k_i, k_j: overlap(ellipses[i], k_i, ellipses[j], k_j), k_min)


def keep_apart(ks, meet, k_min: float = K_MIN):
    """k per region so that the S2 closures are pairwise disjoint, from the
    k each would have alone: the one rule every fit keeps its S2 apart by.
    ``meet(i, j, k_i, k_j)`` says whether region i's S2 at k_i meets region
    j's at k_j.

    Where two S2 meet, both k shrink toward k_min by the same fraction of
    their range, k = k_min + t (k_alone - k_min), t the largest (by
    bisection) at which they are disjoint: the same rule for every pair, and
    k only ever falls, so one pass over the pairs separates them all.
    Returns (the k's, the pairs that had to shrink).

    Raises:
        ValueError: with (i, j) as its args, when the closures of k_min S1_i
            and k_min S1_j meet (S1_i and S1_j themselves, for k_min = 1).
    """
    ks = [float(k) for k in ks]
    shrunk = []
    for i in range(len(ks)):
        for j in range(i + 1, len(ks)):
            if not meet(i, j, ks[i], ks[j]):
                continue
            low_i, low_j = min(k_min, ks[i]), min(k_min, ks[j])
            if meet(i, j, low_i, low_j):
                raise ValueError(i, j)
            lo, hi = 0.0, 1.0  # disjoint at t = lo, overlapping at t = hi
            for _ in range(SEPARATION_STEPS):
                t = 0.5 * (lo + hi)
                if meet(i, j, low_i + t * (ks[i] - low_i), low_j + t * (ks[j] - low_j)):
                    hi = t
                else:
                    lo = t
            ks[i], ks[j] = low_i + lo * (ks[i] - low_i), low_j + lo * (ks[j] - low_j)
            shrunk.append((i, j))
    return ks, shrunk
