"""The region fitted from sampled collisions (systems/sampled_fit.py): Sobol poses,
the joints' box, the minimum-volume ellipsoid in 3 and 7 joints, the coverage
bound against scipy's exact interval, and the driver on a synthetic oracle."""

import math

import numpy as np
import pytest
from scipy import stats

from swerve.systems.ellipsoid import EllipsoidRegion
from swerve.systems.sampled_fit import (
    SampledFit,
    box_share,
    coverage_bound,
    enclosing_ellipsoid,
    fit_ellipsoid,
    fit_sampled,
    joint_box,
    points_in_s1,
    relevant_joints,
    samples_for_bound,
    sampling_resolution,
    sobol_poses,
)


def _ellipsoid(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(Q, c): a random ellipsoid {x : (x - c)' Q (x - c) <= 1} with semi-axes in [0.2, 0.9]."""
    rng = np.random.default_rng(seed)
    axes, _ = np.linalg.qr(rng.normal(size=(n, n)))
    L = np.diag(1.0 / rng.uniform(0.2, 0.9, n)) @ axes.T
    return L.T @ L, rng.uniform(-1, 1, n)


def _on_surface(Q, c, count: int, seed: int, inside: int = 0) -> np.ndarray:
    """count poses on the ellipsoid's surface and ``inside`` more inside it."""
    rng = np.random.default_rng(seed)
    n = len(c)
    u = rng.normal(size=(count + inside, n))
    u /= np.linalg.norm(u, axis=1)[:, None]
    u[count:] *= rng.uniform(size=(inside, 1)) ** (1 / n)
    return c + u @ np.linalg.inv(np.linalg.cholesky(Q))


def _volume_factor(L) -> float:
    """prod(semi-axes) of {|L (x - c)| <= 1}, L square."""
    return 1.0 / abs(np.linalg.det(L))


def test_sobol_poses_in_box_deterministic_and_a_power_of_two():
    lower, upper = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.5, 7.0])
    poses = sobol_poses(lower, upper, 1000, seed=3)
    assert poses.shape == (1024, 3)
    assert np.all(poses >= lower) and np.all(poses <= upper)
    np.testing.assert_array_equal(poses, sobol_poses(lower, upper, 1000, seed=3))
    assert not np.allclose(poses, sobol_poses(lower, upper, 1000, seed=4))
    assert len(sobol_poses(lower, upper, 4096, seed=0)) == 4096
    assert len(sobol_poses(lower, upper, 1, seed=0)) == 1
    # Low discrepancy: each coordinate's 1024 values fill its 1024 equal bins once.
    bins = np.floor((poses - lower) / (upper - lower) * 1024).astype(int)
    assert all(len(set(column)) == 1024 for column in bins.T)
    with pytest.raises(ValueError, match="finite"):
        sobol_poses([0.0, -np.inf], [1.0, 1.0], 8, 0)
    with pytest.raises(ValueError, match="upper > lower"):
        sobol_poses([0.0, 1.0], [1.0, 1.0], 8, 0)


def test_joint_box_keeps_finite_limits_and_centres_2pi_on_the_others():
    lower, upper = joint_box(
        [-1.0, -np.inf, -1e7, 0.0, -2.0],
        [1.0, np.inf, 1e7, 2.0, 3.0],
        continuous=[False, False, False, True, False],
        centre=0.5,
    )
    np.testing.assert_allclose(lower, [-1.0, 0.5 - math.pi, 0.5 - math.pi, 0.5 - math.pi, -2.0])
    np.testing.assert_allclose(upper, [1.0, 0.5 + math.pi, 0.5 + math.pi, 0.5 + math.pi, 3.0])
    lower, upper = joint_box([-np.inf, -1.0], [np.inf, 1.0], None)
    np.testing.assert_allclose(lower, [-math.pi, -1.0])
    np.testing.assert_allclose(upper, [math.pi, 1.0])


def test_relevant_joints_are_those_moving_a_touching_link():
    ancestors = {0: {0}, 1: {0, 1}, 2: {0, 1, 2}, 3: {0, 3}}
    np.testing.assert_array_equal(relevant_joints([{1}, {1, 3}], ancestors), [1, 1, 0, 1])
    np.testing.assert_array_equal(relevant_joints([{0}], ancestors), [1, 0, 0, 0])
    np.testing.assert_array_equal(relevant_joints([], [{0}, {0, 1}], n=3), [0, 0, 0])


@pytest.mark.parametrize("n", [3, 7])
def test_fit_ellipsoid_holds_every_pose_before_and_after_growing(n):
    rng = np.random.default_rng(n)
    clouds = [rng.uniform(-1, 1, size=(3000, n)), rng.normal(size=(3000, n)) * np.arange(1, n + 1)]
    for points in clouds:
        joints = np.ones(n, dtype=bool)
        theta0, L = fit_ellipsoid(points, joints, grow=0.0)
        assert np.all(points_in_s1(L, theta0, points))
        rho = np.linalg.norm((points - theta0) @ L.T, axis=1)
        assert rho.max() > 1 - 1e-5  # tight: some pose on the boundary
        theta0_grown, L_grown = fit_ellipsoid(points, joints, grow=0.1)
        np.testing.assert_allclose(theta0_grown, theta0)
        assert np.all(points_in_s1(L_grown, theta0_grown, points))
        # Each semi-axis grows by exactly 0.1.
        axes = np.sort(1 / np.linalg.svd(L, compute_uv=False))
        grown = np.sort(1 / np.linalg.svd(L_grown, compute_uv=False))
        np.testing.assert_allclose(grown, axes + 0.1, rtol=1e-9)


@pytest.mark.parametrize("n, count", [(3, 400), (7, 3000)])
def test_fit_ellipsoid_recovers_a_known_ellipsoid(n, count):
    Q, c = _ellipsoid(n, seed=n)
    points = _on_surface(Q, c, count, seed=1, inside=count)
    theta0, L = fit_ellipsoid(points, np.ones(n, dtype=bool), grow=0.0)
    np.testing.assert_allclose(theta0, c, atol=2e-3)
    np.testing.assert_allclose(L.T @ L, Q, rtol=0, atol=2e-3 * np.abs(Q).max())
    assert _volume_factor(L) == pytest.approx(1 / math.sqrt(np.linalg.det(Q)), rel=2e-3)


def test_enclosing_ellipsoid_matches_drake_on_all_points():
    from pydrake.geometry.optimization import Hyperellipsoid

    points = np.random.default_rng(5).normal(size=(600, 4)) * [1.0, 2.0, 0.5, 1.5]
    A, c = enclosing_ellipsoid(points)
    direct = Hyperellipsoid.MinimumVolumeCircumscribedEllipsoid(points.T)
    assert abs(np.linalg.det(A)) == pytest.approx(abs(np.linalg.det(direct.A())), rel=1e-4)
    np.testing.assert_allclose(c, direct.center(), atol=1e-4)


def test_fit_ellipsoid_embeds_zero_columns_for_irrelevant_joints():
    Q, c = _ellipsoid(3, seed=11)
    rng = np.random.default_rng(2)
    relevant = _on_surface(Q, c, 300, seed=3, inside=300)
    points = np.zeros((600, 5))
    joints = np.array([True, False, True, False, True])
    points[:, joints] = relevant
    points[:, ~joints] = rng.uniform(-3, 3, size=(600, 2))
    theta0, L = fit_ellipsoid(points, joints, grow=0.05)
    assert L.shape == (3, 5)
    np.testing.assert_array_equal(L[:, ~joints], 0.0)
    np.testing.assert_allclose(theta0[~joints], points[:, ~joints].mean(axis=0))
    region = EllipsoidRegion(theta0=tuple(theta0), L=L, k=1.5)
    assert region.rank == 3
    assert np.all(points_in_s1(L, theta0, points))
    # A cylinder: moving an irrelevant joint far away changes nothing.
    far = points.copy()
    far[:, 1] += 100.0
    assert np.all(points_in_s1(L, theta0, far))


def test_fit_ellipsoid_refuses_degenerate_clouds():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="at least 4 poses"):
        fit_ellipsoid(rng.normal(size=(3, 3)), np.ones(3, dtype=bool), 0.1)
    flat = rng.normal(size=(50, 3))
    flat[:, 2] = flat[:, 0] + flat[:, 1]
    with pytest.raises(ValueError, match="flat"):
        fit_ellipsoid(flat, np.ones(3, dtype=bool), 0.1)
    # Flat only in an irrelevant joint: fine.
    flat[:, 2] = 0.0
    fit_ellipsoid(flat, np.array([True, True, False]), 0.1)
    with pytest.raises(ValueError, match="joints"):
        fit_ellipsoid(flat, np.zeros(3, dtype=bool), 0.1)
    with pytest.raises(ValueError, match="grow"):
        fit_ellipsoid(flat, np.ones(3, dtype=bool), -0.1)


def test_sampling_resolution():
    lower, upper = [0.0, 0.0, -1.0], [2.0, 8.0, 1.0]
    assert sampling_resolution(lower, upper, 4) == pytest.approx((32 / 4) ** (1 / 3))
    mask = [True, True, False]
    assert sampling_resolution(lower, upper, 4, joints=mask) == pytest.approx(2.0)


def test_coverage_bound_known_values_and_scipys_exact_interval():
    assert coverage_bound(299, 299) >= 0.99
    assert coverage_bound(298, 298) < 0.99
    assert coverage_bound(0, 10) == 0.0
    assert coverage_bound(10, 10) == pytest.approx(0.05**0.1)
    for covered, total in [(1, 1), (5, 10), (290, 299), (999, 1000), (37, 40)]:
        exact = stats.binomtest(covered, total).proportion_ci(method="exact", confidence_level=0.90)
        assert coverage_bound(covered, total) == pytest.approx(exact.low, rel=1e-9)
    exact = stats.binomtest(45, 50).proportion_ci(method="exact", confidence_level=0.98)
    assert coverage_bound(45, 50, confidence=0.99) == pytest.approx(exact.low, rel=1e-9)
    with pytest.raises(ValueError, match="no colliding pose"):
        coverage_bound(0, 0)
    with pytest.raises(ValueError):
        coverage_bound(5, 4)


def test_samples_for_bound():
    assert samples_for_bound() == 299
    assert samples_for_bound(0.9, 0.95) == 29
    for target, confidence in [(0.99, 0.95), (0.999, 0.99), (0.95, 0.9), (0.5, 0.5)]:
        n = samples_for_bound(target, confidence)
        assert coverage_bound(n, n, confidence) >= target
        assert n == 1 or coverage_bound(n - 1, n - 1, confidence) < target


def test_the_bound_is_a_bound_in_at_least_90_percent_of_seeds():
    """A fit that misses 2 % of the region: over 200 seeds of 299 colliding poses,
    the 95 % bound lies below the true coverage 0.98 in about 95 % of them."""
    true_coverage, total = 0.98, 299
    below = 0
    for seed in range(200):
        covered = int(np.random.default_rng(seed).binomial(total, true_coverage))
        below += coverage_bound(covered, total) <= true_coverage
    assert below >= 180


def test_points_in_s1_is_vectorised():
    L = np.array([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    theta0 = np.array([1.0, 0.0, 0.0])
    points = np.array([[1.0, 0.0, 9.0], [1.5, 0.0, 0.0], [1.6, 0.0, 0.0], [1.0, -1.01, 0.0]])
    np.testing.assert_array_equal(points_in_s1(L, theta0, points), [True, True, False, False])
    np.testing.assert_array_equal(points_in_s1(L, theta0, [1.0, 0.0, 0.0]), [True])


def test_box_share():
    lower, upper = np.full(3, -1.0), np.full(3, 1.0)
    L = np.eye(3) / 0.5
    analytic = 4 / 3 * math.pi * 0.5**3 / 8
    assert box_share(L, np.zeros(3), lower, upper) == pytest.approx(analytic, rel=0.02)
    # Sticking out of the box: half the ball of radius 0.5 centred on a face.
    half = box_share(L, np.array([1.0, 0.0, 0.0]), lower, upper)
    assert half == pytest.approx(analytic / 2, rel=0.03)
    assert box_share(np.eye(3) / 10.0, np.zeros(3), lower, upper) == 1.0
    # A cylinder along joint 2: the disc's share of the square.
    disc = box_share(np.eye(3)[:2] / 0.5, np.zeros(3), lower, upper, samples=2**12)
    assert disc == pytest.approx(math.pi * 0.25 / 4, rel=0.03)


def _hidden_oracle(L_hidden, centre):
    """Collides inside a hidden ellipse in joints 0 and 1 (joint 2 does not matter):
    link 0 touches, which joints 0 and 1 move."""

    def collides(poses):
        mask = points_in_s1(L_hidden, centre, poses)
        return mask, [{0}] * int(mask.sum())

    return collides


def test_fit_sampled_end_to_end():
    c, s = math.cos(0.6), math.sin(0.6)
    L_hidden = np.diag([1 / 0.8, 1 / 0.4]) @ np.array([[c, s, 0.0], [-s, c, 0.0]])
    centre = np.array([0.5, -0.3, 0.0])
    lower, upper = np.full(3, -math.pi), np.full(3, math.pi)
    result = fit_sampled(
        _hidden_oracle(L_hidden, centre), lower, upper, ancestors={0: {0, 1}, 1: {0, 1, 2}}
    )
    assert isinstance(result, SampledFit)
    np.testing.assert_array_equal(result.joints, [True, True, False])
    np.testing.assert_array_equal(result.L[:, 2], 0.0)
    assert result.samples == 4096 and result.colliding > 50
    assert result.grow == pytest.approx(2 * math.pi / 64)
    assert result.check_colliding >= 250 and result.check_samples >= 4096
    assert result.coverage == 1.0 and result.coverage_bound >= 0.99
    assert 0 < result.box_share < 0.1 and result.wall_s > 0
    # The hidden ellipse lies inside the fitted one (its boundary, at any joint 2).
    boundary = _on_surface(L_hidden[:, :2].T @ L_hidden[:, :2], centre[:2], 2000, seed=4)
    poses = np.column_stack([boundary, np.random.default_rng(5).uniform(-3, 3, 2000)])
    assert np.all(points_in_s1(result.L, result.theta0, poses))
    # Deterministic per seed.
    again = fit_sampled(
        _hidden_oracle(L_hidden, centre), lower, upper, ancestors={0: {0, 1}, 1: {0, 1, 2}}
    )
    np.testing.assert_array_equal(again.L, result.L)


def test_fit_sampled_refuses_when_nothing_collides():
    def never(poses):
        return np.zeros(len(poses), dtype=bool), []

    with pytest.raises(ValueError, match="nothing collides"):
        fit_sampled(never, [-1.0, -1.0], [1.0, 1.0], ancestors=[{0}, {0, 1}], count=64)
