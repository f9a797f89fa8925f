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

from swerve.systems.checks import ScenarioError, number
from swerve.systems.region import solve_a2


def _value(x) -> float:
    return float(x.value()) if hasattr(x, "value") else float(x)


@dataclasses.dataclass(frozen=True)
class EllipsoidRegion:
    """S1 and S2 of one joint-space obstacle in n joints.

    Attributes:
        theta0: the centre theta0 in joint space, rad (n numbers).
        L: the m x n matrix of rank m <= n that makes rho = |L (theta - theta0)|
            (its rows: the ellipsoid's axes over their semi-axes), 1/rad.
        k: S2 is rho < k, k > 1; a2 of the squeeze is derived from it.
    """

    theta0: tuple
    L: tuple
    k: float = 2.0

    def __post_init__(self):
        theta0 = np.asarray(self.theta0, dtype=float)
        L = np.atleast_2d(np.asarray(self.L, dtype=float))
        if theta0.ndim != 1 or not np.all(np.isfinite(theta0)):
            raise ScenarioError("region.theta0", self.theta0, "must be n finite numbers (rad)")
        if L.shape[1] != len(theta0) or not np.all(np.isfinite(L)):
            raise ScenarioError(
                "region.L", self.L, f"must be a finite m x {len(theta0)} matrix (1/rad)"
            )
        if np.linalg.matrix_rank(L) != L.shape[0]:
            raise ScenarioError("region.L", self.L, "must have full row rank m <= n")
        number("region.k", self.k, low=1)
        object.__setattr__(self, "theta0", tuple(theta0))
        object.__setattr__(self, "L", tuple(map(tuple, L)))
        object.__setattr__(self, "_L", L)
        object.__setattr__(self, "_P", np.linalg.pinv(L) @ L)
        object.__setattr__(self, "_a2", solve_a2(self.k))

    @property
    def a2(self) -> float:
        return self._a2

    @property
    def rank(self) -> int:
        return self._L.shape[0]

    def rho(self, theta):
        """rho(theta) = |L (theta - theta0)|: < 1 inside S1, < k inside S2."""
        w = np.asarray(theta) - np.asarray(self.theta0)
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


def squeeze_terms(region: EllipsoidRegion, theta, theta_dot):
    """(D(theta), J = dD/dtheta, h = J_dot theta_dot) at (theta, theta_dot)."""
    theta = np.asarray(theta)
    theta_dot = np.asarray(theta_dot)
    n = len(region.theta0)
    rho = region.rho(theta)
    if _value(rho) >= region.k:
        return theta, np.eye(n), np.zeros(n)
    if _value(rho) <= 1.0:
        raise ValueError(f"theta = {theta} lies in S1 (rho = {_value(rho):.4f} <= 1)")
    L, P = region._L, region._P
    w = theta - np.asarray(region.theta0)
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
    return np.asarray(region.theta0) + (w - w_par) + f * w_par, J, h


def unsqueeze(region: EllipsoidRegion, y):
    """D^-1(y) in closed form: theta with D(theta) = y (theta0 itself, the image
    of all of S1's boundary, has none)."""
    y = np.asarray(y, dtype=float)
    z = y - np.asarray(region.theta0)
    v = region._L @ z
    t = float(np.sqrt(v @ v))  # = |L P z| = n(rho)
    if t >= region.k:
        return y
    if t == 0.0:
        raise ValueError("theta0 is the image of S1's whole boundary: D^-1 is undefined there")
    k, a2 = region.k, region.a2
    rho = k * (1.0 - np.arctan(a2 * (k - t) / k) / a2)
    z_par = region._P @ z
    return np.asarray(region.theta0) + (z - z_par) + (rho / t) * z_par


def ellipse_region(theta0, a: float, b: float, phi0: float, k: float) -> EllipsoidRegion:
    """The paper's ellipse (35) as an EllipsoidRegion: L = diag(1/a, 1/b) R(-phi0)."""
    c, s = np.cos(phi0), np.sin(phi0)
    L = np.diag([1.0 / a, 1.0 / b]) @ np.array([[c, s], [-s, c]])
    return EllipsoidRegion(theta0=tuple(theta0), L=L, k=k)
