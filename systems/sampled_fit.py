"""An ellipsoidal region S1 fitted from sampled collisions in n joints, with a coverage bound.

Where a grid of colliding configurations (``swerve.systems.fit``) is out of reach
(n > 2 joints), the obstacle's joint-space region is sampled instead:

1. ``joint_box`` and ``sobol_poses``: a scrambled Sobol sample of the joints' box.
2. The caller's collision oracle marks the colliding poses and the links that touch.
3. ``relevant_joints``: the joints that move a touching link; the others do not
   matter, and S1 is a cylinder along them (zero columns of L).
4. ``fit_ellipsoid``: the minimum-volume ellipsoid around the colliding poses in
   the relevant joints (Drake's Hyperellipsoid.MinimumVolumeCircumscribedEllipsoid,
   on an active set of the poses), each semi-axis grown by the sampling
   resolution (``sampling_resolution``): theta0 and L of an
   ``swerve.systems.ellipsoid.EllipsoidRegion``.
5. On an independent i.i.d. uniform sample: the share of the colliding poses inside S1
   (``points_in_s1``) and its one-sided Clopper-Pearson lower bound (``coverage_bound``);
   ``samples_for_bound`` colliding poses are needed for a bound of 0.99 at all.
6. ``box_share``: how much of the box S1 fills (how conservative the fit is).

``fit_sampled`` runs all of it and returns a ``SampledFit``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np
from pydrake.geometry.optimization import Hyperellipsoid
from scipy import stats
from scipy.stats import qmc

UNBOUNDED_LIMIT = 1e6
"""A position limit beyond this (rad) counts as none: the joint is continuous."""

RANK_TOL = 1e-6
"""Relative singular-value threshold below which a cloud counts as flat (Drake's default)."""

ACTIVE_SET_TOL = 1e-6
"""A point with rho > 1 + this is outside the active set's ellipsoid and joins the set."""

CHECK_COUNT_MAX = 1 << 19
"""The most poses ``fit_sampled`` draws for its independent coverage check (about
10 s of SceneGraph queries for an arm of a few links)."""

BOX_SHARE_SAMPLES = 2**14
"""Sobol poses ``box_share`` draws by default."""


def sobol_poses(lower, upper, count: int, seed: int = 0) -> np.ndarray:
    """A scrambled Sobol sample of the box [lower, upper].

    The sample's size is ``count`` rounded up to a power of two, 2 ** ceil(log2(count)):
    Sobol points keep their balance (low-discrepancy) properties only in blocks of a
    power of two, so all of the block is returned rather than its first ``count``.

    Args:
        lower: the box's lower corner (n finite numbers).
        upper: the box's upper corner (n finite numbers, each above ``lower``'s).
        count: the fewest poses wanted (>= 1).
        seed: the scrambling's seed (scipy.stats.qmc.Sobol(d=n, scramble=True, seed=seed)):
            the same seed gives the same poses.

    Returns:
        A 2 ** ceil(log2(count)) x n array of poses inside the box.

    Raises:
        ValueError: for a box that is not finite and non-empty in every joint, or count < 1.
    """
    lower, upper = _box(lower, upper)
    if int(count) < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    sampler = qmc.Sobol(d=len(lower), scramble=True, seed=seed)
    unit = sampler.random_base2(m=math.ceil(math.log2(int(count))))
    return qmc.scale(unit, lower, upper)


def _box(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    lower = np.atleast_1d(np.asarray(lower, dtype=float))
    upper = np.atleast_1d(np.asarray(upper, dtype=float))
    if lower.shape != upper.shape or lower.ndim != 1:
        raise ValueError(f"lower {lower} and upper {upper} must be two vectors of n numbers")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise ValueError(f"the box [{lower}, {upper}] must be finite (see joint_box)")
    if not np.all(upper > lower):
        raise ValueError(f"the box [{lower}, {upper}] must have upper > lower in every joint")
    return lower, upper


def joint_box(lower, upper, continuous=None, centre=0.0) -> tuple[np.ndarray, np.ndarray]:
    """The box to sample from the joints' position limits.

    A joint is unbounded when ``continuous`` says so or either of its limits is
    infinite or beyond ``UNBOUNDED_LIMIT`` (1e6, rad); its interval is then the
    2 pi one centred on ``centre``. Finite limits are kept.

    Args:
        lower: the joints' lower position limits (n numbers, rad; may be -inf).
        upper: the joints' upper position limits (n numbers, rad; may be inf).
        continuous: an optional boolean mask (n) of joints to treat as continuous
            whatever their limits.
        centre: the centre of an unbounded joint's interval (one number or n numbers, rad).

    Returns:
        (lower, upper): two float arrays of n finite numbers.
    """
    lower = np.atleast_1d(np.asarray(lower, dtype=float)).copy()
    upper = np.atleast_1d(np.asarray(upper, dtype=float)).copy()
    if lower.shape != upper.shape or lower.ndim != 1:
        raise ValueError(f"lower {lower} and upper {upper} must be two vectors of n numbers")
    unbounded = ~(np.abs(lower) <= UNBOUNDED_LIMIT) | ~(np.abs(upper) <= UNBOUNDED_LIMIT)
    if continuous is not None:
        unbounded |= np.broadcast_to(np.asarray(continuous, dtype=bool), lower.shape)
    centre = np.broadcast_to(np.asarray(centre, dtype=float), lower.shape)
    lower[unbounded] = centre[unbounded] - math.pi
    upper[unbounded] = centre[unbounded] + math.pi
    return lower, upper


def relevant_joints(
    touching: Iterable[set], ancestors: Mapping[int, set] | Sequence[set], n: int | None = None
) -> np.ndarray:
    """The joints that move some link touching the obstacle.

    Args:
        touching: for each colliding pose, the set of link indices touching the obstacle.
        ancestors: ``ancestors[b]``, the set of joint indices (0..n-1) that move link b.
        n: the number of joints; by default one more than the largest joint index in
            ``ancestors``.

    Returns:
        A boolean mask of n joints, True for those that move a touching link.
    """
    sets = ancestors.values() if isinstance(ancestors, Mapping) else ancestors
    if n is None:
        n = 1 + max((max(joints) for joints in sets if joints), default=-1)
    links = set().union(*touching)
    mask = np.zeros(n, dtype=bool)
    mask[sorted(set().union(*(ancestors[b] for b in links)))] = True
    return mask


def _whiten(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y, mean, W) with y = (points - mean) W of unit covariance; raises on a flat cloud."""
    mean = points.mean(axis=0)
    _, sigma, vt = np.linalg.svd(points - mean, full_matrices=False)
    if sigma[-1] <= RANK_TOL * sigma[0]:
        raise ValueError(
            f"the {len(points)} poses are flat (singular values {sigma}): they span fewer "
            f"than {points.shape[1]} dimensions, and no ellipsoid of full dimension is the "
            "smallest around them"
        )
    W = vt.T * (math.sqrt(len(points)) / sigma)
    return (points - mean) @ W, mean, W


def _circumscribed(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drake's minimum-volume ellipsoid {x : |A (x - c)| <= 1} around the rows of points."""
    ellipsoid = Hyperellipsoid.MinimumVolumeCircumscribedEllipsoid(
        np.asfortranarray(points.T), rank_tol=RANK_TOL
    )
    return ellipsoid.A(), ellipsoid.center()


def enclosing_ellipsoid(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-volume ellipsoid {x : |A (x - c)| <= 1} around every row of ``points``.

    Drake's solver (a log-det cone program) takes seconds on thousands of points in
    7-D and may fail to converge on large clouds, so it runs on an active set: the
    points extreme along the axes and 4 m random directions of the whitened cloud;
    fit; add the (at most m (m + 3) / 2, the most support points an ellipsoid needs)
    points farthest outside; refit, until none is outside by more than
    ``ACTIVE_SET_TOL``. The ellipsoid of a subset that holds every point is the
    ellipsoid of all of them, so the result is the exact minimum. Last, A is scaled
    down by the largest rho (at most 1 + 1e-6 and a solver's tolerance), so that every
    point has rho <= 1 exactly. The cloud is whitened first (the fit is affine
    invariant), which keeps the solver well conditioned.

    Args:
        points: N x m poses, N >= m + 1, spanning all m dimensions.

    Returns:
        (A, c): an m x m matrix and the centre (m).

    Raises:
        ValueError: for fewer than m + 1 points or a flat cloud.
    """
    points = np.asarray(points, dtype=float)
    count, m = points.shape
    if count < m + 1:
        raise ValueError(f"an ellipsoid in {m} joints needs at least {m + 1} poses, got {count}")
    y, mean, W = _whiten(points)
    batch = m * (m + 3) // 2
    if count <= 4 * batch:
        active = np.arange(count)
    else:
        directions = np.vstack([np.eye(m), np.random.default_rng(0).normal(size=(4 * m, m))])
        along = y @ directions.T
        active = np.union1d(np.argmax(along, axis=0), np.argmin(along, axis=0))
    while True:
        A, c = _circumscribed(y[active])
        rho = np.linalg.norm((y - c) @ A.T, axis=1)
        outside = np.setdiff1d(np.flatnonzero(rho > 1.0 + ACTIVE_SET_TOL), active)
        if len(outside) == 0:
            break
        active = np.union1d(active, outside[np.argsort(-rho[outside])][:batch])
    A = A / (max(1.0, rho.max()) * (1.0 + 1e-12))
    # y = W'(x - mean): |A (y - c)| = |A W' (x - mean - W'^-1 c)|.
    return A @ W.T, mean + np.linalg.solve(W.T, c)


def fit_ellipsoid(points, joints, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-volume ellipsoid around colliding poses in the relevant joints, grown.

    The poses are projected onto the relevant joints, their minimum-volume ellipsoid
    found (``enclosing_ellipsoid``: exact, every pose inside, on an active set), and
    each semi-axis grown by ``grow``: with A = U diag(1 / s) V', the grown ellipsoid
    is U diag(1 / (s + grow)) V', which holds the ungrown one. L embeds it in the
    relevant columns (zeros elsewhere); theta0 takes the relevant coordinates from
    the centre and the others, which do not matter, from the poses' mean.

    Args:
        points: N x n colliding poses (rad).
        joints: boolean mask (n) of the relevant joints, m of them (m >= 1).
        grow: what to add to each semi-axis (rad, >= 0): the sampling resolution.

    Returns:
        (theta0, L): n numbers and an m x n matrix of rank m, as EllipsoidRegion takes.

    Raises:
        ValueError: for fewer than m + 1 poses, poses flat in the relevant joints
            (they span fewer than m dimensions: the minimum-volume ellipsoid is flat
            too, and one of full dimension would have to be invented), no relevant
            joint, or a negative grow.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    joints = np.asarray(joints, dtype=bool)
    if joints.shape != (points.shape[1],) or not joints.any():
        raise ValueError(f"joints must mask {points.shape[1]} joints with one True at least")
    if not (grow >= 0.0 and math.isfinite(grow)):
        raise ValueError(f"grow must be a finite number >= 0 (rad), got {grow}")
    if not np.all(np.isfinite(points)):
        raise ValueError("the poses must be finite")
    A, centre = enclosing_ellipsoid(points[:, joints])
    U, inverse_axes, Vt = np.linalg.svd(A)
    grown = U @ np.diag(1.0 / (1.0 / inverse_axes + grow)) @ Vt
    L = np.zeros((int(joints.sum()), len(joints)))
    L[:, joints] = grown
    theta0 = points.mean(axis=0)
    theta0[joints] = centre
    return theta0, L


def sampling_resolution(lower, upper, count: int, joints=None) -> float:
    """The typical spacing of ``count`` Sobol poses in the box, (volume / count) ** (1 / d).

    Args:
        lower: the box's lower corner (n numbers, rad).
        upper: the box's upper corner (n numbers, rad).
        count: how many poses were drawn.
        joints: an optional boolean mask (n): the spacing in those d joints only (the
            projection of a Sobol sample onto some of its coordinates is one too).

    Returns:
        The spacing (rad).
    """
    lower, upper = _box(lower, upper)
    widths = upper - lower if joints is None else (upper - lower)[np.asarray(joints, dtype=bool)]
    if len(widths) == 0 or count < 1:
        raise ValueError("the resolution needs at least one joint and one pose")
    return float(np.exp((np.sum(np.log(widths)) - math.log(count)) / len(widths)))


def coverage_bound(covered: int, total: int, confidence: float = 0.95) -> float:
    """The one-sided Clopper-Pearson lower confidence bound of a binomial proportion.

    It is beta.ppf(1 - confidence, covered, total - covered + 1), and 0 when
    covered == 0; a one-sided bound at 95 % equals the lower end of the two-sided
    exact interval at 90 %.

    Args:
        covered: the successes (0 <= covered <= total).
        total: the trials (>= 1).
        confidence: the bound's confidence, in (0, 1).

    Returns:
        p_low with P(p_low <= p) >= confidence for the true proportion p.

    Raises:
        ValueError: for total == 0 (no trial: no bound) or counts out of range.
    """
    if total == 0:
        raise ValueError("no colliding pose was checked: the coverage has no bound")
    if not (0 <= covered <= total) or not (0.0 < confidence < 1.0):
        raise ValueError(f"need 0 <= covered ({covered}) <= total ({total}), 0 < confidence < 1")
    if covered == 0:
        return 0.0
    return float(stats.beta.ppf(1.0 - confidence, covered, total - covered + 1))


def samples_for_bound(target: float = 0.99, confidence: float = 0.95) -> int:
    """The fewest trials n for which n successes of n give ``coverage_bound`` >= target.

    With all covered the bound is (1 - confidence) ** (1 / n), so n >= ln(1 - confidence)
    / ln(target): 299 for 0.99 at 95 %.

    Args:
        target: the bound wanted, in (0, 1).
        confidence: the bound's confidence, in (0, 1).

    Returns:
        The smallest such n.
    """
    if not (0.0 < target < 1.0) or not (0.0 < confidence < 1.0):
        raise ValueError(f"target ({target}) and confidence ({confidence}) must lie in (0, 1)")
    n = max(1, math.ceil(math.log(1.0 - confidence) / math.log(target)))
    while n > 1 and (1.0 - confidence) ** (1.0 / (n - 1)) >= target:  # rounding
        n -= 1
    while (1.0 - confidence) ** (1.0 / n) < target:
        n += 1
    return n


def points_in_s1(L, theta0, points) -> np.ndarray:
    """rho = |L (theta - theta0)| <= 1 for each row theta of ``points`` (N x n)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    rho = np.linalg.norm((points - np.asarray(theta0, dtype=float)) @ np.asarray(L).T, axis=1)
    return rho <= 1.0


def box_share(L, theta0, lower, upper, samples: int | None = None, seed: int = 0) -> float:
    """The share of the box [lower, upper] that S1 fills.

    For m = n the ratio of volumes, unit-ball volume * prod(semi-axes) / box volume,
    would overstate it where S1 sticks out of the box (and for m < n S1 is an
    unbounded cylinder), so this is the Monte-Carlo share of a Sobol sample of the
    box inside S1: error about 1 / samples to 1 / sqrt(samples).

    Args:
        L: the region's m x n matrix.
        theta0: its centre (n).
        lower: the box's lower corner (n).
        upper: the box's upper corner (n).
        samples: Sobol poses to draw (rounded up to a power of two); ``BOX_SHARE_SAMPLES``
            (2 ** 14) by default.
        seed: the Sobol scrambling's seed.

    Returns:
        The share, in [0, 1].
    """
    poses = sobol_poses(lower, upper, samples or BOX_SHARE_SAMPLES, seed)
    return float(np.mean(points_in_s1(L, theta0, poses)))


@dataclasses.dataclass(frozen=True)
class SampledFit:
    """A region fitted from sampled collisions, and how well it covers them.

    Attributes:
        theta0: the region's centre (n numbers, rad).
        L: its m x n matrix (zero columns for the irrelevant joints, 1/rad).
        joints: boolean mask (n) of the relevant joints.
        grow: what each semi-axis was grown by: the sampling resolution (rad).
        samples: how many poses the fit sample drew.
        colliding: how many of them collide (the poses fitted).
        coverage: the share of the check sample's colliding poses inside S1 (nan if none).
        coverage_bound: its one-sided lower confidence bound (0 if no pose collides).
        check_samples: how many poses the independent check sample drew.
        check_colliding: how many of them collide.
        box_share: the share of the box inside S1 (``box_share``).
        wall_s: the wall time of the whole fit and check, oracle calls included (s).
    """

    theta0: np.ndarray
    L: np.ndarray
    joints: np.ndarray
    grow: float
    samples: int
    colliding: int
    coverage: float
    coverage_bound: float
    check_samples: int
    check_colliding: int
    box_share: float
    wall_s: float


def _stream_seed(seed: int, stream: int) -> int:
    """A seed for the stream-th sample of a fit, independent of the other streams and seeds."""
    return int(np.random.SeedSequence([int(seed), stream]).generate_state(1)[0])


def _oracle(collides, poses) -> tuple[np.ndarray, list]:
    mask, touching = collides(poses)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (len(poses),):
        raise ValueError(f"the oracle's mask must have {len(poses)} entries, got {mask.shape}")
    touching = list(touching)
    if len(touching) != int(mask.sum()):
        raise ValueError("the oracle must give one set of touching links per colliding pose")
    return mask, touching


def fit_sampled(
    collides: Callable[[np.ndarray], tuple[np.ndarray, list]],
    lower,
    upper,
    *,
    ancestors: Mapping[int, set] | Sequence[set],
    count: int = 4096,
    check_count: int | None = None,
    seed: int = 0,
    confidence: float = 0.95,
    joints=None,
) -> SampledFit:
    """Fit a region to sampled collisions and bound its coverage on an independent sample.

    Draws ``count`` Sobol poses with ``seed``, asks the oracle which collide, finds the
    relevant joints, fits the ellipsoid grown by the sampling resolution in those
    joints, then draws an independent sample of i.i.d. uniform poses (a seed of its
    own; by default 1.5 x enough for samples_for_bound() colliding poses, between
    ``count`` and CHECK_COUNT_MAX). The coverage is the share of its colliding poses
    inside S1, with its Clopper-Pearson bound, which holds as stated because the check
    poses are independent uniform draws (scrambled Sobol poses are uniform only one at
    a time).

    Args:
        collides: the oracle: for an N x n array of poses, (a boolean mask of N, the set
            of touching link indices for each colliding pose in order).
        lower, upper: the box's corners (n finite numbers each, rad; see ``joint_box``).
        ancestors: ``ancestors[b]``, the set of joints that move link b.
        count: the fit sample's size (rounded up to a power of two).
        check_count: the check sample's size (rounded up to a power of two); see above.
        seed: the seed of both samples (each derives its own from it).
        confidence: the coverage bound's confidence.
        joints: the mask of joints to fit in (default: ``relevant_joints``).

    Returns the ``SampledFit``. Raises ValueError when nothing collides in the fit
    sample, no joint moves a touching link, or the colliding poses are too few or flat
    for ``fit_ellipsoid``.
    """
    start = time.perf_counter()
    lower, upper = _box(lower, upper)
    poses, mask, joints, grow = _fit_sample(collides, lower, upper, count, seed, ancestors, joints)
    theta0, L = fit_ellipsoid(poses[mask], joints, grow)
    if check_count is None:
        check_count = _check_count(confidence, float(mask.mean()), count)
    check, covered, total = _check_sample(collides, lower, upper, check_count, seed, L, theta0)
    return SampledFit(
        theta0=theta0,
        L=L,
        joints=joints,
        grow=grow,
        samples=len(poses),
        colliding=int(mask.sum()),
        coverage=covered / total if total else float("nan"),
        coverage_bound=coverage_bound(covered, total, confidence) if total else 0.0,
        check_samples=len(check),
        check_colliding=total,
        box_share=box_share(L, theta0, lower, upper, seed=_stream_seed(seed, 2)),
        wall_s=time.perf_counter() - start,
    )


def _check_count(confidence: float, share: float, count: int) -> int:
    """The check sample's default size: enough that samples_for_bound()
    colliding poses are expected at the fit sample's collision ``share``,
    1.5 x over (i.i.d. draws fall short of their expected count about half
    the time), at least ``count`` and at most CHECK_COUNT_MAX."""
    wanted = 1.5 * samples_for_bound(confidence=confidence) / share
    return int(min(max(math.ceil(wanted), count), CHECK_COUNT_MAX))


def _fit_sample(collides, lower, upper, count: int, seed: int, ancestors, joints):
    """(the fit sample's poses, its collision mask, the joints to fit in, the
    growth): ``count`` Sobol poses of the box, measured; raises ValueError
    when none collides or no joint moves a touching link."""
    poses = sobol_poses(lower, upper, count, _stream_seed(seed, 0))
    mask, touching = _oracle(collides, poses)
    if not mask.any():
        raise ValueError(f"nothing collides in the fit sample of {len(poses)} poses (seed {seed})")
    if joints is None:
        joints = relevant_joints(touching, ancestors, n=len(lower))
    joints = np.asarray(joints, dtype=bool)
    if not joints.any():
        raise ValueError("no joint moves a link that touches the obstacle: S1 would be all")
    return poses, mask, joints, sampling_resolution(lower, upper, len(poses), joints)


def _check_sample(collides, lower, upper, count: int, seed: int, L, theta0):
    """(the check sample, its colliding poses inside S1, its colliding poses):
    ``count`` i.i.d. uniform poses of the box, from a stream of their own."""
    rng = np.random.default_rng(_stream_seed(seed, 1))
    check = rng.uniform(lower, upper, size=(count, len(lower)))
    check_mask, _ = _oracle(collides, check)
    covered = int(np.sum(points_in_s1(L, theta0, check[check_mask])))
    return check, covered, int(check_mask.sum())
