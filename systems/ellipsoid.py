"""The squeeze D of one region in n joints (docs/reading.md, section 11), as plain functions.

A region is (theta0 in R^n, L in R^(m x n) of rank m <= n, k > 1), with
rho(theta) = |L (theta - theta0)|, S1 = {rho <= 1} and S2 = {rho < k}. The
paper's ellipse (35) is m = n = 2 with L = diag(1/a, 1/b) R(-phi0), where
rho = r / mu(phi). Where m < n, the joints whose columns of L are zero do not
move a link that touches the obstacle, and S1 is a cylinder along them.

With P = L+ L (the projection onto L's row space), w = theta - theta0,
w_par = P w and the normalised squeeze of section 3,
n(rho) = k - (k / a2) tan(a2 (1 - rho / k)) on [1, k] (n(1) = 0, n(k) = k,
n'(k) = 1, n''(k) = 0):

    D(theta) = theta0 + (w - w_par) + (n(rho) / rho) w_par   for 1 < rho < k,
    D(theta) = theta                                          for rho >= k.

Its inverse and Jacobian are closed-form (``unsqueeze``, ``squeeze_terms``), and
so is h = J_dot theta_dot. Every function takes float or AutoDiffXd arrays (the
tests differentiate them with AutoDiffXd).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from swerve.systems.checks import MIN_AXIS_LENGTH, ScenarioError, check_array, number
from swerve.systems.region import JointSpaceRegion, solve_a2


def _value(x) -> float:
    return float(x.value()) if hasattr(x, "value") else float(x)


@dataclasses.dataclass(frozen=True)
class EllipsoidRegion:
    """S1 and S2 of one joint-space obstacle in n joints.

    Attributes:
        theta0: the centre theta0 in joint space, rad (n numbers).
        L: an ellipsoid region's m x n matrix of rank m <= n that makes
            rho = |L (theta - theta0)| (its rows: the ellipsoid's axes over
            their semi-axes), 1/rad; or give semi_axes (and axes).
        k: S2 is rho < k, k > 1; a2 of the squeeze is derived from it.
        semi_axes: instead of L, the ellipsoid's m semi-axes, rad.
        axes: with semi_axes, the m orthogonal axes they lie along, each n
            numbers (the first m joint axes when absent); a joint that no
            axis moves along is one that does not matter.
    """

    theta0: tuple
    L: tuple | None = None
    k: float = 2.0
    semi_axes: tuple | None = None
    axes: tuple | None = None

    def __post_init__(self):
        try:
            theta0 = np.asarray(self.theta0, dtype=float)
        except (TypeError, ValueError):
            theta0 = np.array([np.nan])
        if theta0.ndim != 1 or not len(theta0) or not np.all(np.isfinite(theta0)):
            raise ScenarioError("region.theta0", self.theta0, "must be n finite numbers (rad)")
        check_array("region.theta0", theta0, self.theta0)
        if self.L is None:
            if self.semi_axes is None:
                raise ScenarioError(
                    "region.L", None, "an ellipsoid region needs L, or semi_axes (and axes)"
                )
            L = _axes_matrix(theta0, self.semi_axes, self.axes)
        else:
            if self.semi_axes is not None or self.axes is not None:
                key = "semi_axes" if self.semi_axes is not None else "axes"
                raise ScenarioError(
                    f"region.{key}", getattr(self, key), "give L or semi_axes (and axes), not both"
                )
            try:
                if np.asarray(self.L).dtype == bool:
                    raise TypeError
                L = np.atleast_2d(np.asarray(self.L, dtype=float))
            except (TypeError, ValueError):
                raise ScenarioError("region.L", self.L, "must be a matrix of numbers") from None
        if L.ndim != 2 or L.shape[1] != len(theta0) or not np.all(np.isfinite(L)):
            raise ScenarioError(
                "region.L", self.L, f"must be a finite m x {len(theta0)} matrix (1/rad)"
            )
        if self.L is not None:
            check_array("region.L", L, self.L)
        if L.shape[0] > L.shape[1] or np.linalg.matrix_rank(L) != L.shape[0]:
            raise ScenarioError("region.L", self.L, "must have full row rank m <= n")
        object.__setattr__(self, "k", number("region.k", self.k, low=1))
        object.__setattr__(self, "theta0", tuple(theta0.tolist()))
        if self.L is not None:
            object.__setattr__(self, "L", tuple(map(tuple, L.tolist())))
        else:
            object.__setattr__(self, "semi_axes", tuple(np.asarray(self.semi_axes, float).tolist()))
            if self.axes is not None:
                axes = np.atleast_2d(np.asarray(self.axes, dtype=float))
                object.__setattr__(self, "axes", tuple(map(tuple, axes.tolist())))
        object.__setattr__(self, "_theta0", theta0)  # as an array, once (the hot path)
        object.__setattr__(self, "_L", L)
        object.__setattr__(self, "_P", np.linalg.pinv(L) @ L)
        object.__setattr__(self, "_a2", solve_a2(self.k))

    @property
    def matrix(self) -> np.ndarray:
        """L as an array (m x n)."""
        return self._L

    @property
    def a2(self) -> float:
        return self._a2

    @property
    def rank(self) -> int:
        return self._L.shape[0]

    def rho(self, theta):
        """rho(theta) = |L (theta - theta0)|: < 1 inside S1, < k inside S2."""
        w = np.asarray(theta) - self._theta0
        v = self._L @ w
        return np.sqrt(v @ v)


def normalised_squeeze(region: EllipsoidRegion, rho):
    """(n, n', n'') of n(rho) = k - (k / a2) tan(a2 (1 - rho / k))."""
    k, a2 = region.k, region.a2
    u = a2 * (1.0 - rho / k)
    t = np.tan(u)
    sec2 = 1.0 + t * t
    return k - (k / a2) * t, sec2, -(2.0 * a2 / k) * sec2 * t


def squeeze(region: EllipsoidRegion, theta):
    """D(theta); raises ValueError inside S1 (rho <= 1), where D is undefined."""
    return squeeze_terms(region, theta, np.zeros(len(region.theta0)))[0]


def squeeze_terms(region: EllipsoidRegion, theta, theta_dot, *, strict: bool = True):
    """(D(theta), J = dD/dtheta, h = J_dot theta_dot) at (theta, theta_dot).

    Inside S1 (rho <= 1) D is not a squeeze any more: ``strict`` raises
    ValueError there; otherwise D's formula is continued (n(rho) < 0 for
    rho < 1, the point thrown through theta0, as the paper's nu is for
    r < mu), which only a run that has already entered S1 evaluates; theta0
    itself (rho = 0) raises either way."""
    theta = np.asarray(theta)
    theta_dot = np.asarray(theta_dot)
    n = len(region.theta0)
    rho = region.rho(theta)
    if _value(rho) >= region.k:
        return theta, np.eye(n), np.zeros(n)
    if _value(rho) <= (1.0 if strict else 0.0):
        raise ValueError(f"theta = {theta} lies in S1 (rho = {_value(rho):.4f} <= 1)")
    L, P = region._L, region._P
    w = theta - region._theta0
    w_par = P @ w
    nu, nu1, nu2 = normalised_squeeze(region, rho)
    f = nu / rho
    f1 = (nu1 * rho - nu) / rho**2
    f2 = nu2 / rho - 2.0 * (nu1 * rho - nu) / rho**3
    grad = L.T @ (L @ w) / rho
    J = np.eye(n) - P + f * P + np.outer(f1 * w_par, grad)
    rho_dot = grad @ theta_dot
    Lv = L @ theta_dot
    h = (
        2.0 * f1 * rho_dot * (P @ theta_dot)
        + (f2 * rho_dot**2 + f1 * ((Lv @ Lv) / rho - rho_dot**2 / rho)) * w_par
    )
    return region._theta0 + (w - w_par) + f * w_par, J, h


def unsqueeze(region: EllipsoidRegion, y):
    """D^-1(y) in closed form: theta with D(theta) = y (theta0 itself, the image
    of all of S1's boundary, has none)."""
    y = np.asarray(y, dtype=float)
    z = y - region._theta0
    v = region._L @ z
    t = float(np.sqrt(v @ v))  # = |L P z| = n(rho)
    if t >= region.k:
        return y
    if t == 0.0:
        raise ValueError("theta0 is the image of S1's whole boundary: D^-1 is undefined there")
    k, a2 = region.k, region.a2
    rho = k * (1.0 - np.arctan(a2 * (k - t) / k) / a2)
    z_par = region._P @ z
    return region._theta0 + (z - z_par) + (rho / t) * z_par


def _axes_matrix(theta0, semi_axes, axes) -> np.ndarray:
    """L = diag(1 / semi_axes) axes (unit rows), checked."""
    try:
        semi = np.asarray(semi_axes, dtype=float)
    except (TypeError, ValueError):
        semi = np.array([np.nan])
    if semi.ndim != 1 or not len(semi) or not np.all(np.isfinite(semi)) or np.any(semi <= 0):
        raise ScenarioError("region.semi_axes", semi_axes, "must be positive numbers (rad)")
    check_array("region.semi_axes", semi, semi_axes)
    n = len(theta0)
    if axes is None:
        if len(semi) > n:
            raise ScenarioError("region.semi_axes", semi_axes, f"must be at most {n} numbers")
        axes = np.eye(n)[: len(semi)]
    try:
        axes = np.atleast_2d(np.asarray(axes, dtype=float))
    except (TypeError, ValueError):
        axes = np.full((1, 1), np.nan)
    if axes.shape != (len(semi), n) or not np.all(np.isfinite(axes)):
        raise ScenarioError(
            "region.axes", axes.tolist(), f"must be {len(semi)} axes of {n} numbers each"
        )
    check_array("region.axes", axes, axes.tolist())
    norms = np.linalg.norm(axes, axis=1)
    if np.any(norms < MIN_AXIS_LENGTH):
        raise ScenarioError(
            "region.axes", axes.tolist(), f"each axis must be at least {MIN_AXIS_LENGTH:g} long"
        )
    unit = axes / norms[:, None]
    if not np.allclose(unit @ unit.T, np.eye(len(semi)), atol=1e-6):
        raise ScenarioError("region.axes", axes.tolist(), "must be mutually orthogonal axes")
    return np.diag(1.0 / semi) @ unit


def axes_region(theta0, semi_axes, axes=None, k: float = 2.0) -> EllipsoidRegion:
    """The region whose S1 has the given semi-axes (rad) along the given
    orthogonal axes (rows; the first joint axes when None)."""
    return EllipsoidRegion(theta0=tuple(theta0), semi_axes=tuple(semi_axes), axes=axes, k=k)


def ellipse_region(theta0, a: float, b: float, phi0: float, k: float) -> EllipsoidRegion:
    """The paper's ellipse (35) as an EllipsoidRegion: L = diag(1/a, 1/b) R(-phi0)."""
    c, s = np.cos(phi0), np.sin(phi0)
    L = np.diag([1.0 / a, 1.0 / b]) @ np.array([[c, s], [-s, c]])
    return EllipsoidRegion(theta0=tuple(theta0), L=L, k=k)


def as_ellipsoid(region) -> EllipsoidRegion:
    """An EllipsoidRegion, or the paper's elliptic JointSpaceRegion as one."""
    if isinstance(region, EllipsoidRegion):
        return region
    return ellipse_region(region.theta0, region.a, region.b, region.phi0, region.k)


def semi_axes(region: EllipsoidRegion) -> tuple[np.ndarray, np.ndarray]:
    """(semi-axes, unit axes as rows) of S1, largest first: L = diag(1/s) V'."""
    _, sv, Vt = np.linalg.svd(region._L, full_matrices=False)
    order = np.argsort(sv)
    return 1.0 / sv[order], Vt[order]


class JointTransform:
    """psi = D in n joints, the identity output map (docs/reading.md, section
    11): D = D_i on S2_i of each region (their S2 closures pairwise disjoint),
    the identity elsewhere; x = D(theta) is in joint coordinates. The same
    hot-path interface as swerve.systems.composition.Transform (flat floats
    in, flat tuples out), sized by ``num_joints``.

    Args:
        regions: one or more EllipsoidRegions of the same number of joints.
    """

    output = "identity"
    is_paper = False

    def __init__(self, regions):
        regions = (regions,) if isinstance(regions, EllipsoidRegion) else tuple(regions)
        if not regions or not all(isinstance(r, EllipsoidRegion) for r in regions):
            raise ValueError(f"regions must be one or more EllipsoidRegions, got {regions!r}")
        n = len(regions[0].theta0)
        if any(len(r.theta0) != n for r in regions):
            raise ValueError("every region must have as many joints as the first")
        self.regions = regions
        self.num_joints = n
        self.center = regions[0].theta0

    def __repr__(self) -> str:
        return f"JointTransform({len(self.regions)} region(s), {self.num_joints} joints)"

    def _holding(self, theta):
        """The region whose S2 holds theta (rho < k), or None. D maps each S2
        onto itself, so the same region holds y = D(theta)."""
        for region in self.regions:
            if region.rho(theta) < region.k:
                return region
        return None

    def values(self, theta, theta_dot):
        """(x, x_dot, J, h) as arrays."""
        theta = np.asarray(theta, dtype=float)
        theta_dot = np.asarray(theta_dot, dtype=float)
        region = self._holding(theta)
        if region is None:
            n = self.num_joints
            return theta, theta_dot, np.eye(n), np.zeros(n)
        y, J, h = squeeze_terms(region, theta, theta_dot, strict=False)
        return y, J @ theta_dot, J, h

    def terms(self, *state) -> tuple:
        """x, x_dot, J (row-major) and h at (theta, theta_dot): n (n + 3) floats."""
        n = self.num_joints
        x, x_dot, J, h = self.values(state[:n], state[n:])
        return (*x.tolist(), *x_dot.tolist(), *J.ravel().tolist(), *h.tolist())

    def inverse_terms(self, *x_and_rate) -> tuple:
        """theta = D^-1(x) and its rate J(theta)^-1 x_rate: 2n floats."""
        n = self.num_joints
        y = np.asarray(x_and_rate[:n], dtype=float)
        rate = np.asarray(x_and_rate[n:], dtype=float)
        region = self._holding(y)
        if region is None:
            return tuple(x_and_rate)
        theta = unsqueeze(region, y)
        _, J, _ = squeeze_terms(region, theta, np.zeros(n), strict=False)
        return (*theta.tolist(), *np.linalg.solve(J, rate).tolist())

    def inverse(self, x) -> np.ndarray:
        """theta = psi^-1(x), without its rate."""
        y = np.asarray(x, dtype=float)[: self.num_joints]
        region = self._holding(y)
        return y.copy() if region is None else unsqueeze(region, y)

    def output_terms(self, *state) -> tuple:
        """x_r = P(theta_r) and its rate: the identity."""
        return tuple(state)

    def output_acceleration(self, *x_and_rate) -> tuple:
        """h_P of the identity output map: zero."""
        return (0.0,) * self.num_joints

    def s1_ratio(self, theta) -> tuple[float, int]:
        """(min_i rho_i(theta), i): < 1 inside that region's S1."""
        rhos = [float(r.rho(np.asarray(theta, dtype=float))) for r in self.regions]
        i = int(np.argmin(rhos))
        return rhos[i], i


# A region far from anything, so that a scenario can be built for its geometry
# before its own region is known.
_NOWHERE = JointSpaceRegion(theta0=(90.0, 90.0), a=0.01, b=0.01, phi0=0.0, k=2.0)


def nowhere(n: int = 2):
    """A region far from anything in n joints (_NOWHERE for two)."""
    if n == 2:
        return _NOWHERE
    return EllipsoidRegion(theta0=(90.0,) * n, L=100.0 * np.eye(n), k=2.0)
