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
import math

import numpy as np

from swerve.systems.checks import MIN_AXIS_LENGTH, ScenarioError, check_array, number
from swerve.systems.n_joint_kernels import normalised, rho_kernel, squeeze_kernel, unsqueeze_kernel


def _value(x) -> float:
    return float(x.value()) if hasattr(x, "value") else float(x)


def solve_a2(k: float) -> float:
    """The root a2 in (0, pi / (2 (1 - 1/k))) of tan(a2 (1 - 1/k)) = a2.

    This is the constant that makes the squeeze vanish on S1's boundary
    (docs/reading.md, section 3); k = 2 gives a2 = 2.33112, the paper's
    printed 2.33.
    """
    if not k > 1.0 or not math.isfinite(k):
        raise ValueError(f"k must be a finite number greater than 1, got {k!r}")
    c = 1.0 - 1.0 / k
    # f(a) = tan(c a) - a is negative just above 0 (slope c - 1 < 0) and tends
    # to +inf as c a -> pi/2, with exactly one root in between: bisect.
    lo, hi = 1e-12, (0.5 * math.pi / c) * (1.0 - 1e-15)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if math.tan(c * mid) - mid > 0.0:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 4e-16 * hi:
            break
    return 0.5 * (lo + hi)


ELLIPSE_KEYS = ("a", "b", "phi0")
"""The paper's ellipse (35): its semi-axes and the angle of the a-axis."""


@dataclasses.dataclass(frozen=True)
class EllipsoidRegion:
    """S1 and S2 of one joint-space obstacle: the one region of every arm.

    rho(theta) = |L (theta - theta0)| with L of rank m <= n; S1 is rho <= 1
    and S2 is rho < k. Give its shape one of three ways: the paper's ellipse
    (a, b, phi0; two joints), L, or semi_axes (and axes).

    Attributes:
        theta0: the centre theta0 of S1 and S2 in joint space, rad (n numbers).
        a, b: the paper's ellipse (35) in two joints: its semi-axes, rad,
            a along phi0.
        phi0: the angle of the ellipse's a-axis in the (theta1, theta2)
            plane, rad; L = diag(1/a, 1/b) R(-phi0).
        k: S2's boundary is rho = k (k mu(phi) for the ellipse), k > 1; a2
            of the squeeze is derived from it. With fit = true: the k of
            every region (above 1.2, as every fitted k), or absent to let the
            fit choose the largest k <= 2 that keeps S2 inside the joints'
            range and the start and goal outside S2 (lowering the k of two
            regions whose S2 would meet); a fit that leaves no k > 1.2 is
            refused.
        L: instead of (a, b, phi0), an m x n matrix of rank m <= n (its rows:
            the ellipsoid's axes over their semi-axes), 1/rad.
        semi_axes: instead of L, the ellipsoid's m semi-axes, rad.
        axes: with semi_axes, the m orthogonal axes they lie along, each n
            numbers (the first m joint axes when absent); a joint that no
            axis moves along is one that does not matter.

    An ellipse in two joints (rank 2, however given) has the paper's
    parameters as ``ellipse`` = (a, b, phi0): exactly those given, or derived
    from L; its psi is computed by the paper's closed forms.
    """

    theta0: tuple
    a: float | None = None
    b: float | None = None
    phi0: float | None = None
    k: float = 2.0
    L: tuple | None = None
    semi_axes: tuple | None = None
    axes: tuple | None = None

    def __post_init__(self):
        try:
            _no_bool_or_text("region.theta0", self.theta0)
            theta0 = np.asarray(self.theta0, dtype=float)
        except (TypeError, ValueError) as err:
            if isinstance(err, ScenarioError):
                raise
            theta0 = np.array([np.nan])
        if theta0.ndim != 1 or not len(theta0) or not np.all(np.isfinite(theta0)):
            raise ScenarioError("region.theta0", self.theta0, "must be n finite numbers (rad)")
        check_array("region.theta0", theta0, self.theta0)
        given = [name for name in ("L", "semi_axes") if getattr(self, name) is not None]
        given += [name for name in ELLIPSE_KEYS if getattr(self, name) is not None][:1]
        if len(given) > 1 or (self.axes is not None and self.semi_axes is None):
            key = given[-1] if len(given) > 1 else "axes"
            raise ScenarioError(
                f"region.{key}",
                getattr(self, key),
                "give the region's shape one way: a, b and phi0 (two joints), L, or semi_axes "
                "(and axes)",
            )
        if not given:
            raise ScenarioError(
                "region.L", None, "a region needs a, b and phi0 (two joints), L, or semi_axes"
            )
        object.__setattr__(self, "k", number("region.k", self.k, low=1))
        if given[0] in ELLIPSE_KEYS:
            L, ellipse = self._ellipse_matrix(theta0)
        else:
            L = self._given_matrix(theta0)
            ellipse = _ellipse_of(L, self.semi_axes, self.axes)
        object.__setattr__(self, "theta0", tuple(theta0.tolist()))
        # As an array of its own, once: contiguous and writable, as the kernels take it.
        object.__setattr__(self, "_theta0", np.array(theta0, dtype=float))
        object.__setattr__(self, "_L", np.array(L, dtype=float))
        P = np.linalg.pinv(L) @ L
        if np.linalg.matrix_rank(P) != L.shape[0]:
            raise ScenarioError(
                f"region.{given[0]}",
                getattr(self, given[0]),
                "gives no region: its axes are too uneven",
            )
        object.__setattr__(self, "_P", np.ascontiguousarray(P))
        object.__setattr__(self, "_a2", solve_a2(self.k))
        object.__setattr__(self, "_ellipse", ellipse)
        planar = None
        if ellipse is not None:
            planar = tuple(float(v) for v in (*theta0, *ellipse, self.k, self._a2))
        object.__setattr__(self, "_planar", planar)

    def _ellipse_matrix(self, theta0) -> tuple[np.ndarray, tuple]:
        """L and (a, b, phi0) of the paper's ellipse, checked."""
        for name in ELLIPSE_KEYS:
            if getattr(self, name) is None:
                raise ScenarioError(
                    f"region.{name}", None, "the paper's ellipse needs a, b and phi0 together"
                )
        a = number("region.a", self.a, low=0, unit="rad")
        b = number("region.b", self.b, low=0, unit="rad")
        phi0 = number("region.phi0", self.phi0, unit="rad")
        c, s = math.cos(phi0), math.sin(phi0)
        L = np.diag([1.0 / a, 1.0 / b]) @ np.array([[c, s], [-s, c]])
        if L.shape[1] != len(theta0):
            raise ScenarioError(
                "region.a",
                a,
                f"a, b and phi0 give an ellipse in two joints, and theta0 has {len(theta0)}: "
                "give L or semi_axes (and axes)",
            )
        for name, value in zip(ELLIPSE_KEYS, (a, b, phi0), strict=True):
            object.__setattr__(self, name, value)
        return L, (a, b, phi0)

    def _given_matrix(self, theta0) -> np.ndarray:
        """L from L or semi_axes (and axes), checked."""
        if self.L is None:
            L = _axes_matrix(theta0, self.semi_axes, self.axes)
            object.__setattr__(self, "semi_axes", tuple(np.asarray(self.semi_axes, float).tolist()))
            if self.axes is not None:
                axes = np.atleast_2d(np.asarray(self.axes, dtype=float))
                object.__setattr__(self, "axes", tuple(map(tuple, axes.tolist())))
            return L
        _no_bool_or_text("region.L", self.L)
        try:
            L = np.atleast_2d(np.asarray(self.L, dtype=float))
        except (TypeError, ValueError):
            raise ScenarioError("region.L", self.L, "must be a matrix of numbers") from None
        if L.ndim != 2 or L.shape[1] != len(theta0) or not np.all(np.isfinite(L)):
            raise ScenarioError(
                "region.L", self.L, f"must be a finite m x {len(theta0)} matrix (1/rad)"
            )
        check_array("region.L", L, self.L)
        if L.shape[0] > L.shape[1] or np.linalg.matrix_rank(L) != L.shape[0]:
            raise ScenarioError("region.L", self.L, "must have full row rank m <= n")
        object.__setattr__(self, "L", tuple(map(tuple, L.tolist())))
        return L

    @property
    def matrix(self) -> np.ndarray:
        """L as an array (m x n)."""
        return self._L

    @property
    def a2(self) -> float:
        """The constant a2 of the squeeze, derived from k (see solve_a2)."""
        return self._a2

    @property
    def rank(self) -> int:
        return self._L.shape[0]

    @property
    def ellipse(self) -> tuple[float, float, float] | None:
        """(a, b, phi0) of an ellipse in two joints (rank 2), None for any
        other shape: the paper's parameters, exact where given, derived from
        L otherwise. The regions with it are the ones the paper's closed
        forms of psi serve."""
        return self._ellipse

    @property
    def planar(self) -> tuple[float, ...] | None:
        """(theta01, theta02, a, b, phi0, k, a2) of an ellipse in two joints,
        as floats: the parameters the compiled 2 x 2 kernels take
        (swerve.systems.region); None for any other shape."""
        return self._planar

    def replace(self, **changes) -> EllipsoidRegion:
        """dataclasses.replace, where giving the shape in one form drops the
        other: a, b, phi0 replace L, semi_axes and axes, and the other way
        round (as a scenario file's region gives its shape one way)."""
        if any(k in changes for k in ("L", "semi_axes", "axes")):
            changes = {**dict.fromkeys(ELLIPSE_KEYS), **changes}
            if "L" in changes:
                changes = {"semi_axes": None, "axes": None, **changes}
            else:
                changes = {"L": None, **changes}
        elif any(k in changes for k in ELLIPSE_KEYS):
            changes = {"L": None, "semi_axes": None, "axes": None, **changes}
        return dataclasses.replace(self, **changes)

    def table(self) -> dict:
        """The region as a scenario file's table, its shape in the form it
        was given (a, b, phi0; L; or semi_axes and axes), plain floats."""
        out = {"theta0": list(self.theta0)}
        for name in ("a", "b", "phi0", "L", "semi_axes", "axes"):
            value = getattr(self, name)
            if value is not None:
                out[name] = [list(v) for v in value] if name in ("L", "axes") else value
        if isinstance(out.get("semi_axes"), tuple):
            out["semi_axes"] = list(out["semi_axes"])
        return out | {"k": float(self.k)}

    def rho(self, theta):
        """rho(theta) = |L (theta - theta0)|: < 1 inside S1, < k inside S2."""
        w = np.asarray(theta) - self._theta0
        v = self._L @ w
        return np.sqrt(v @ v)


def _no_bool_or_text(key: str, value) -> None:
    """Refuses a true/false or a string among a value's numbers (numpy would
    read them as 1.0 or parse them)."""
    items = [value]
    while items:
        item = items.pop()
        if isinstance(item, bool | np.bool_ | str | bytes):
            raise ScenarioError(key, value, f"must hold numbers only, not {item!r}")
        if isinstance(item, list | tuple | np.ndarray):
            items.extend(item.tolist() if isinstance(item, np.ndarray) else item)


def _ellipse_of(L: np.ndarray, semi_axes, axes) -> tuple[float, float, float] | None:
    """(a, b, phi0) of a square L of two rows, None for another shape: a and
    b from semi_axes where given (exact), else the SVD's; phi0 the angle of
    a's axis (in (-pi/2, pi/2] where derived: an axis has no sign)."""
    if L.shape != (2, 2):
        return None
    if semi_axes is not None:
        a, b = (float(v) for v in semi_axes)
        first = np.eye(2)[0] if axes is None else np.asarray(axes[0], dtype=float)
    else:
        _, sv, Vt = np.linalg.svd(L)
        a, b = float(1.0 / sv[1]), float(1.0 / sv[0])
        first = Vt[1] if Vt[1][0] > 0 or (Vt[1][0] == 0 and Vt[1][1] > 0) else -Vt[1]
    return a, b, math.atan2(first[1], first[0])


def normalised_squeeze(region: EllipsoidRegion, rho):
    """(n, n', n'') of n(rho) = k - (k / a2) tan(a2 (1 - rho / k))."""
    formula = normalised if isinstance(rho, float) else normalised.py_func
    return formula(region.k, region.a2, rho)


def squeeze(region: EllipsoidRegion, theta):
    """D(theta); raises ValueError inside S1 (rho <= 1), where D is undefined."""
    return squeeze_terms(region, theta, np.zeros(len(region.theta0)))[0]


def _floats(*arrays) -> bool:
    """Whether every array holds floats (the compiled kernels' inputs), not
    AutoDiffXd (the functions as written serve those)."""
    return all(a.dtype == np.float64 for a in arrays)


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
    floats = _floats(theta, theta_dot)
    rho = rho_kernel(region._theta0, region._L, theta) if floats else region.rho(theta)
    if _value(rho) >= region.k:
        return theta, np.eye(n), np.zeros(n)
    if _value(rho) <= (1.0 if strict else 0.0):
        raise ValueError(f"theta = {theta} lies in S1 (rho = {_value(rho):.4f} <= 1)")
    normal = normalised_squeeze(region, rho)
    terms = squeeze_kernel if floats else squeeze_kernel.py_func
    return terms(region._theta0, region._L, region._P, theta, theta_dot, rho, *normal)


def unsqueeze(region: EllipsoidRegion, y):
    """D^-1(y) in closed form: theta with D(theta) = y (theta0 itself, the image
    of all of S1's boundary, has none)."""
    y = np.asarray(y, dtype=float)
    return unsqueeze_kernel(region._theta0, region._L, region._P, region.k, region.a2, y)


def _axes_matrix(theta0, semi_axes, axes) -> np.ndarray:
    """L = diag(1 / semi_axes) axes (unit rows), checked."""
    _no_bool_or_text("region.semi_axes", semi_axes)
    if axes is not None:
        _no_bool_or_text("region.axes", axes)
    given = axes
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
        shown = axes.tolist() if given is None else given
        raise ScenarioError("region.axes", shown, f"must be {len(semi)} axes of {n} numbers each")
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


def semi_axes(region: EllipsoidRegion) -> tuple[np.ndarray, np.ndarray]:
    """(semi-axes, unit axes as rows) of S1, largest first: L = diag(1/s) V'."""
    _, sv, Vt = np.linalg.svd(region._L, full_matrices=False)
    order = np.argsort(sv)
    return 1.0 / sv[order], Vt[order]


def nowhere(n: int = 2) -> EllipsoidRegion:
    """A region far from anything in n joints, so that a scenario can be
    built for its geometry before its own region is known."""
    return EllipsoidRegion(theta0=(90.0,) * n, semi_axes=(0.01,) * n, k=2.0)


PAPER_REGION = EllipsoidRegion(theta0=(0.5 * math.pi, 0.0), a=1.78, b=0.42, phi0=-1.03, k=2.0)
"""The paper's obstacle region (Section 4.3): the ellipse (35) about
theta0 = (pi/2, 0) with a = 1.78, b = 0.42, phi0 = -1.03 rad and k = 2."""
