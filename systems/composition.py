"""psi = P o D, the one coordinate transformation of every arm (docs/reading.md, sections 9 and 11).

D squeezes each region's S1 into its theta0 on that region's S2 and is the
identity elsewhere; P, the output map, is an object: the identity (x in
joint coordinates, any number of joints) or the polar map psi0 about a
centre (two joints). For an ellipse in two joints the squeeze is radial,
and the paper's psi factors as psi0 o D1 with

    D1(theta) = theta0 + nu(r, phi) e_r(phi)   for r < k mu(phi),  theta beyond,

(so psi0(D1(theta)) = (phi, nu)). Squeezes whose S2 closures are disjoint
compose: D = D_i on S2_i and the identity elsewhere, in any order, and
D^-1 = D_i^-1 on S2_i. The output map P is the polar map psi0 about the first
region's theta0 (exactly the paper for one region) or the identity
(Cartesian x = D(theta): psi is the identity away from the obstacles).

J and h in closed form: with the polar rates of theta about theta0_i
(phi_dot, nu_dot) and the second-order terms (phi_ddot, nu_ddot) of
region.psi_terms,

    J_D = e_r grad(nu)' + nu e_phi grad(phi)',
    h_D = (nu_ddot - nu phi_dot^2) e_r + (2 nu_dot phi_dot + nu phi_ddot) e_phi,

and for x = P(y), y = D(theta): J = J_P J_D, h = J_P h_D + h_P(y, J_D theta_dot).

For any other region D is swerve.systems.ellipsoid's squeeze, and J_P, h_P
are P's own (PolarMap.compose).

Transform holds the regions and the output map and gives the blocks what
they need in their hot-path form (floats in, flat tuples out): psi's terms,
psi^-1 with its rate, and the reference x_r = P(theta_r) with its rate.
``psi_value`` is psi written again from its definition for any scalar type
(float or AutoDiffXd): the independent form the tests differentiate.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from swerve.systems.ellipsoid import EllipsoidRegion, solve_a2
from swerve.systems.n_joint_kernels import squeezes_flat, unsqueezes_flat
from swerve.systems.region import (
    inverse_kernel,
    mu,
    mu_derivatives,
    psi_inverse_and_rate_terms,
    psi_kernel,
    psi_terms,
)

OUTPUT_MAPS = ("polar", "identity")
"""The output maps P of psi = P o D by name: "polar" (psi0 about the first
region's theta0; the paper for one region) or "identity" (x = D(theta))."""


class IdentityMap:
    """The output map P = identity: x = D(theta), in joint coordinates of
    their own ranges (no coordinate wraps); the paper's feedback scales
    (28)-(32) do not apply."""

    name = "identity"
    wraps: tuple[int, ...] = ()
    coordinates = None  # x's names: x1 ... xn
    reference_coordinates = None  # x_r's: x_ref1 ... x_refn

    def check(self, num_joints: int) -> None:
        """Any number of coordinates."""

    def compose(self, y, y_dot, J, h):
        """(x, x_dot, J, h) of x = P(y): y's own."""
        return y, y_dot, J, h

    def invert(self, x, x_rate):
        """y = P^-1(x) and its rate."""
        return x, x_rate

    def reference(self, *state) -> tuple:
        """x_r = P(theta_r) and its rate, flat."""
        return tuple(state)

    def acceleration(self, *x_and_rate) -> tuple:
        """h_P along a straight theta_r: zero."""
        return (0.0,) * (len(x_and_rate) // 2)


class PolarMap:
    """The output map P = psi0 (10) about ``center``: x = (phi, r) of the
    squeezed point y = D(theta). phi wraps; with one elliptic region about
    the same centre, psi = P o D is the paper's (14), and its feedback scales
    (28)-(32) apply."""

    name = "polar"
    wraps: tuple[int, ...] = (0,)
    coordinates = ("phi", "nu")  # x's names
    reference_coordinates = ("phi_ref", "r_ref")  # x_r's: P(theta_r) is not squeezed

    def __init__(self, center):
        try:
            values = [float(c) for c in center if not isinstance(c, bool | str)]
        except (TypeError, ValueError):
            values = []
        if not (len(values) == len(center) == len(self.coordinates)) or not all(
            math.isfinite(c) for c in values
        ):
            raise ValueError(f"the polar map's centre must be two finite numbers, got {center!r}")
        self.center = tuple(values)

    @classmethod
    def applies(cls, num_joints: int) -> bool:
        """Whether the polar map applies to psi of ``num_joints``: it takes
        the two coordinates of a plane."""
        return num_joints == len(cls.coordinates)

    def check(self, num_joints: int) -> None:
        """Raises ValueError unless the polar map applies (applies)."""
        if not self.applies(num_joints):
            raise ValueError(
                f"the polar output map is defined for two joints, and psi has {num_joints}: use "
                '"identity"'
            )

    def compose(self, y, y_dot, J, h):
        """(x, x_dot, J, h) of x = P(y) with y's J and h: J_P J and J_P h + h_P."""
        phi, r, phi_dot, r_dot = _polar_of(self.center, *y, *y_dot)
        d1, d2 = y[0] - self.center[0], y[1] - self.center[1]
        JP = np.array([[-d2 / (r * r), d1 / (r * r)], [d1 / r, d2 / r]])
        hP = np.array([-2.0 * r_dot * phi_dot / r, r * phi_dot * phi_dot])
        return np.array([phi, r]), np.array([phi_dot, r_dot]), JP @ J, JP @ h + hP

    def invert(self, x, x_rate):
        """y = P^-1(x) and its rate."""
        c, s = math.cos(x[0]), math.sin(x[0])
        y = np.array([self.center[0] + x[1] * c, self.center[1] + x[1] * s])
        rate = np.array(
            [x_rate[1] * c - x[1] * x_rate[0] * s, x_rate[1] * s + x[1] * x_rate[0] * c]
        )
        return y, rate

    def reference(self, q1, q2, w1, w2) -> tuple:
        """x_r = P(theta_r) and its rate: (phi, r, phi', r')."""
        d1, d2 = q1 - self.center[0], q2 - self.center[1]
        if d1 == 0.0 and d2 == 0.0:
            raise ValueError(
                f"theta = ({q1}, {q2}) is theta0 = {self.center}, where phi is undefined"
            )
        return _polar_of(self.center, q1, q2, w1, w2)

    def acceleration(self, x1, x2, x_rate1, x_rate2) -> tuple[float, float]:
        """h_P along a straight theta_r: phi'' = -2 r' phi' / r, r'' = r phi'^2."""
        return -2.0 * x_rate2 * x_rate1 / x2, x2 * x_rate1 * x_rate1


def output_map(name_or_map, regions) -> IdentityMap | PolarMap:
    """The output map P: an IdentityMap or PolarMap given, or one by name
    (OUTPUT_MAPS), the polar one about the first region's theta0."""
    if isinstance(name_or_map, IdentityMap | PolarMap):
        return name_or_map
    if name_or_map == "polar":
        return PolarMap(regions[0].theta0)
    if name_or_map == "identity":
        return IdentityMap()
    raise ValueError(f"output must be one of {', '.join(OUTPUT_MAPS)}, got {name_or_map!r}")


def default_output(regions) -> str:
    """psi's output map where none is asked for: polar where every region is
    an ellipse in two joints (the paper's psi), the identity otherwise."""
    return "polar" if all(r.ellipse is not None for r in regions) else "identity"


def _polar_of(center, y1, y2, w1, w2) -> tuple:
    """(phi, r, phi_dot, r_dot) of the point (y1, y2) moving at (w1, w2),
    about ``center``."""
    d1, d2 = y1 - center[0], y2 - center[1]
    r2 = d1 * d1 + d2 * d2
    r = math.sqrt(r2)
    return math.atan2(d2, d1), r, (d1 * w2 - d2 * w1) / r2, (d1 * w1 + d2 * w2) / r


def radial_squeeze_flat(region: EllipsoidRegion, q1, q2, v1, v2) -> tuple | None:
    """(y, y_dot, J_D row-major, h_D) of one region's squeeze D as ten floats,
    or None where theta lies outside S2 (D is the identity there)."""
    d1, d2 = q1 - region.theta0[0], q2 - region.theta0[1]
    if math.hypot(d1, d2) >= region.k * mu_derivatives(region, math.atan2(d2, d1))[0]:
        return None
    phi, nu, phi_dot, nu_dot, g11, g12, g21, g22, phi_ddot, nu_ddot = psi_terms(
        region, q1, q2, v1, v2
    )
    c, s = math.cos(phi), math.sin(phi)
    # e_r = (c, s), e_phi = (-s, c); J_D = e_r grad(nu)' + nu e_phi grad(phi)'.
    hr = nu_ddot - nu * phi_dot * phi_dot
    hphi = 2.0 * nu_dot * phi_dot + nu * phi_ddot
    return (
        region.theta0[0] + nu * c,
        region.theta0[1] + nu * s,
        nu_dot * c - nu * phi_dot * s,
        nu_dot * s + nu * phi_dot * c,
        c * g21 - nu * s * g11,
        c * g22 - nu * s * g12,
        s * g21 + nu * c * g11,
        s * g22 + nu * c * g12,
        hr * c - hphi * s,
        hr * s + hphi * c,
    )


class Transform:
    """psi = P o D for regions whose S2 closures are pairwise disjoint, in any
    number of joints.

    D = D_i on S2_i of each region and the identity elsewhere; P is the
    output map (``output``: "polar", "identity", or an IdentityMap or
    PolarMap). One elliptic region with the polar output map is the paper's
    psi (14). Where every region is an ellipse in two joints, psi is computed
    by the paper's closed forms (swerve.systems.region, the 2 x 2 kernels,
    bit for bit as the paper's figures were made); otherwise by the squeeze
    of any region (swerve.systems.ellipsoid) and P's own J_P and h_P. The
    caller checks disjointness (swerve.diagrams.fitting.check_regions);
    where two S2 overlapped, the first region holding theta would win.

    Every method is in the blocks' hot-path form: flat floats in, flat
    tuples out, sized by ``num_joints``.

    Args:
        regions: the EllipsoidRegions, at least one, of as many joints each;
            the first one's theta0 centres the polar output map.
        output: P, by name (OUTPUT_MAPS) or as an object; the default is
            default_output(regions).
    """

    def __init__(self, regions, output=None):
        regions = (regions,) if isinstance(regions, EllipsoidRegion) else tuple(regions)
        if not regions or not all(isinstance(r, EllipsoidRegion) for r in regions):
            raise ValueError(f"regions must be one or more EllipsoidRegions, got {regions!r}")
        n = len(regions[0].theta0)
        if any(len(r.theta0) != n for r in regions):
            raise ValueError("every region must have as many joints as the first")
        self.regions = regions
        self.output_map = output_map(default_output(regions) if output is None else output, regions)
        self.output_map.check(n)
        self._polar = self.output_map.name == "polar"  # once, not on every evaluation
        self._shape_arrays = None  # the regions' arrays for the compiled squeezes
        self.center = getattr(self.output_map, "center", regions[0].theta0)
        self.num_joints = n
        # The 2 x 2 kernels, chosen by the regions' shape: the paper's closed forms.
        self._planar = all(r.ellipse is not None for r in regions)
        if self._planar:
            self.terms, self.inverse_terms = self._planar_terms, self._planar_inverse_terms
            self.s1_ratio = self._planar_s1_ratio
            if self.is_paper:  # the paper's psi, with no composition in the hot path
                self.terms = partial(psi_kernel, *regions[0].planar)
                self.inverse_terms = partial(inverse_kernel, *regions[0].planar)

    @property
    def is_paper(self) -> bool:
        """One elliptic region and the polar output map about its theta0: the
        paper's psi (14)."""
        return (
            len(self.regions) == 1
            and self._planar
            and self._polar
            and self.center == self.regions[0].theta0
        )

    @property
    def wraps(self) -> tuple[int, ...]:
        """The coordinates of x whose error wraps into (-pi, pi] (P's)."""
        return self.output_map.wraps

    def __repr__(self) -> str:
        return (
            f"Transform({len(self.regions)} region(s), {self.num_joints} joints, "
            f"output={self.output_map.name!r})"
        )

    # --- any region ------------------------------------------------------

    def _shapes(self) -> tuple:
        """The regions' centres, L, P = L+ L, k and a2, each a tuple over the
        regions: what the compiled squeezes take (built once)."""
        if self._shape_arrays is None:
            regions = self.regions
            self._shape_arrays = (
                tuple(r._theta0 for r in regions),
                tuple(r._L for r in regions),
                tuple(r._P for r in regions),
                tuple(float(r.k) for r in regions),
                tuple(float(r.a2) for r in regions),
            )
        return self._shape_arrays

    def _squeezed(self, theta, theta_dot) -> np.ndarray:
        """(y, y_dot, J_D row-major, h_D) of D, flat; raises ValueError at a
        region's theta0."""
        held, flat = squeezes_flat(*self._shapes(), theta, theta_dot)
        if held <= -2:
            raise ValueError(
                f"theta = {theta.tolist()} lies in S1 of regions[{-2 - held}] where rho = 0 "
                "(its theta0, or a point differing from it only in joints the region does not "
                "involve), where psi is undefined"
            )
        return flat

    def values(self, theta, theta_dot):
        """(x, x_dot, J, h) as arrays."""
        n = self.num_joints
        if self._planar:
            state = np.concatenate([np.asarray(theta, float), np.asarray(theta_dot, float)])
            t = self.terms(*state.tolist())
            J = np.array(t[2 * n : 2 * n + n * n]).reshape(n, n)
            return np.array(t[:n]), np.array(t[n : 2 * n]), J, np.array(t[2 * n + n * n :])
        theta = np.ascontiguousarray(theta, dtype=float)
        flat = self._squeezed(theta, np.ascontiguousarray(theta_dot, dtype=float))
        J = flat[2 * n : 2 * n + n * n].reshape(n, n)
        return self.output_map.compose(flat[:n], flat[n : 2 * n], J, flat[2 * n + n * n :])

    def terms(self, *state) -> tuple:
        """x, x_dot, J (row-major) and h at (theta, theta_dot): n (n + 3) floats."""
        n = self.num_joints
        theta, theta_dot = np.array(state[:n], dtype=float), np.array(state[n:], dtype=float)
        if not self._polar:  # P is the identity: psi's terms are D's
            return tuple(self._squeezed(theta, theta_dot).tolist())
        x, x_dot, J, h = self.values(theta, theta_dot)
        return (*x.tolist(), *x_dot.tolist(), *J.ravel().tolist(), *h.tolist())

    def inverse_terms(self, *x_and_rate) -> tuple:
        """theta = psi^-1(x) = D^-1(P^-1(x)) and its rate J^-1 x_rate: 2n floats."""
        n = self.num_joints
        y, rate = self.output_map.invert(
            np.asarray(x_and_rate[:n], dtype=float), np.asarray(x_and_rate[n:], dtype=float)
        )
        y, rate = np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(rate, dtype=float)
        held, flat = unsqueezes_flat(*self._shapes(), y, rate)
        if held <= -2:
            raise ValueError(
                f"x = {list(x_and_rate[:n])} maps where rho = 0 for regions[{-2 - held}], the "
                "image of its S1's boundary, where psi^-1 is undefined"
            )
        return tuple(flat.tolist())

    def inverse(self, x) -> np.ndarray:
        """theta = psi^-1(x), without its rate."""
        n = self.num_joints
        x = np.asarray(x, dtype=float)[:n]
        return np.array(self.inverse_terms(*x.tolist(), *(0.0,) * n)[:n])

    def output_terms(self, *state) -> tuple:
        """P(theta) and its rate for theta moving at theta_dot: x_r of a
        reference theta_r (docs/reading.md, section 9: x_r = P(theta_r), so the
        arm follows D^-1(theta_r), the reference pushed out of every S1)."""
        return self.output_map.reference(*state)

    def output_acceleration(self, *x_and_rate) -> tuple:
        """The second derivative of x_r = P(theta_r) along a straight theta_r
        (theta_r'' = 0, as the piecewise-linear reference between waypoints):
        h_P at (x_r, x_r')."""
        return self.output_map.acceleration(*x_and_rate)

    def s1_ratio(self, theta) -> tuple[float, int]:
        """(min_i rho_i(theta), i): how far theta is from the nearest S1
        (< 1 inside that region's S1)."""
        rhos = [float(r.rho(np.asarray(theta, dtype=float))) for r in self.regions]
        i = int(np.argmin(rhos))
        return rhos[i], i

    # --- the 2 x 2 kernels: ellipses in two joints --------------------------

    def _planar_terms(self, q1, q2, v1, v2) -> tuple:
        """x, x_dot, J (row-major) and h of psi at (theta, theta_dot): ten floats."""
        y = None
        for region in self.regions:  # at most one S2 holds theta: D = D_i there
            y = radial_squeeze_flat(region, q1, q2, v1, v2)
            if y is not None:
                break
        if y is None:
            y = (q1, q2, v1, v2, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
        if not self._polar:
            return y
        y1, y2, w1, w2, j11, j12, j21, j22, hd1, hd2 = y
        phi, r, phi_dot, r_dot = _polar_of(self.center, y1, y2, w1, w2)
        d1, d2 = y1 - self.center[0], y2 - self.center[1]
        r2 = r * r
        p11, p12, p21, p22 = -d2 / r2, d1 / r2, d1 / r, d2 / r
        return (
            phi,
            r,
            phi_dot,
            r_dot,
            p11 * j11 + p12 * j21,
            p11 * j12 + p12 * j22,
            p21 * j11 + p22 * j21,
            p21 * j12 + p22 * j22,
            p11 * hd1 + p12 * hd2 - 2.0 * r_dot * phi_dot / r,
            p21 * hd1 + p22 * hd2 + r * phi_dot * phi_dot,
        )

    def _planar_inverse_terms(self, x1, x2, x_rate1, x_rate2) -> tuple:
        """theta = psi^-1(x) and its rate: four floats. D_i^-1 where P^-1(x)
        lies in S2_i (D_i maps S2_i minus S1_i onto S2_i minus theta0_i), the
        identity elsewhere."""
        if self._polar:
            c, s = math.cos(x1), math.sin(x1)
            y1, y2 = self.center[0] + x2 * c, self.center[1] + x2 * s
            w1, w2 = x_rate2 * c - x2 * x_rate1 * s, x_rate2 * s + x2 * x_rate1 * c
        else:
            y1, y2, w1, w2 = x1, x2, x_rate1, x_rate2
        for region in self.regions:
            phi, nu, phi_rate, nu_rate = _polar_of(region.theta0, y1, y2, w1, w2)
            if nu < region.k * mu_derivatives(region, phi)[0]:
                return psi_inverse_and_rate_terms(region, phi, nu, phi_rate, nu_rate)
        return y1, y2, w1, w2

    def _planar_s1_ratio(self, theta) -> tuple[float, int]:
        """(min_i r_i / mu_i(phi_i), i), in the plane of theta."""
        best, index = math.inf, 0
        for i, region in enumerate(self.regions):
            d1, d2 = theta[0] - region.theta0[0], theta[1] - region.theta0[1]
            ratio = math.hypot(d1, d2) / mu(region, math.atan2(d2, d1))
            if ratio < best:
                best, index = ratio, i
        return best, index


def as_transform(region_or_transform) -> Transform:
    """A Transform, or the one of a single EllipsoidRegion (for an ellipse in
    two joints, the paper's psi)."""
    if isinstance(region_or_transform, Transform):
        return region_or_transform
    return Transform((region_or_transform,))


def composed_terms(regions, theta, theta_dot, output: str = "polar"):
    """(x, J, h) of psi = P o D at (theta, theta_dot), as arrays."""
    x, _, J, h = Transform(regions, output).values(theta, theta_dot)
    return x, J, h


def composed_inverse(regions, x, output: str = "polar") -> np.ndarray:
    """theta = psi^-1(x) of psi = P o D."""
    return Transform(regions, output).inverse(x)


def psi_value(regions, theta, output: str = "polar"):
    """x = psi(theta) = P(D(theta)) of elliptic regions in two joints, from the
    definitions of docs/reading.md, sections 3 and 9, for any scalar type
    with sin, cos, tan, atan2 and sqrt (float or pydrake's AutoDiffXd):
    nu(r, phi) = k mu - (k mu / a2) tan(a2 (1 - r / (k mu))) in S2,
    D(theta) = theta0 + nu e_r there. Written apart from the closed forms of
    J and h, which the tests check against it."""
    from pydrake.math import atan2, cos, sin, sqrt, tan

    y = list(theta)
    for region in regions:
        d1, d2 = theta[0] - region.theta0[0], theta[1] - region.theta0[1]
        r = sqrt(d1 * d1 + d2 * d2)
        phi = atan2(d2, d1)
        a, b, phi0 = region.ellipse
        u = phi - phi0
        m = a * b / sqrt((a * sin(u)) ** 2 + (b * cos(u)) ** 2)
        K = region.k * m
        if _value(r) < _value(K):
            a2 = solve_a2(region.k)
            nu = K - (K / a2) * tan(a2 * (1.0 - r / K))
            y = [region.theta0[0] + nu * cos(phi), region.theta0[1] + nu * sin(phi)]
            break
    if output == "identity":
        return y
    d1, d2 = y[0] - regions[0].theta0[0], y[1] - regions[0].theta0[1]
    return [atan2(d2, d1), sqrt(d1 * d1 + d2 * d2)]


def _value(v) -> float:
    return float(v.value()) if hasattr(v, "value") else float(v)
