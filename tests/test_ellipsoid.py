"""The squeeze D of a region in n joints (docs/reading.md, section 11): D, its
closed-form inverse, J and h against AutoDiffXd in 3 and 7 joints, a region of
rank m < n included; the paper's 2-D squeeze as its m = n = 2 case."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from swerve.diagrams import PAPER
from swerve.systems.checks import ScenarioError
from swerve.systems.composition import radial_squeeze_flat
from swerve.systems.ellipsoid import (
    EllipsoidRegion,
    squeeze,
    squeeze_terms,
    unsqueeze,
)


def _region(n: int, m: int, seed: int) -> EllipsoidRegion:
    rng = np.random.default_rng(seed)
    axes, _ = np.linalg.qr(rng.normal(size=(n, n)))
    L = np.diag(1.0 / rng.uniform(0.2, 0.8, m)) @ axes[:m]
    return EllipsoidRegion(theta0=tuple(rng.uniform(-1, 1, n)), L=L, k=1.8)


def _in_s2(region: EllipsoidRegion, rng) -> np.ndarray:
    """A pose with 1 < rho < k (and a component along L's null space)."""
    n = len(region.theta0)
    while True:
        direction = rng.normal(size=n)
        rho1 = region.rho(np.asarray(region.theta0) + direction)
        if rho1 > 1e-3:
            target = rng.uniform(1.05, 0.95 * region.k)
            return np.asarray(region.theta0) + direction * target / rho1


CASES = [(3, 3), (3, 2), (7, 7), (7, 3)]


@pytest.mark.parametrize("n, m", CASES)
def test_d_inverse_undoes_d(n, m):
    region, rng = _region(n, m, seed=n + m), np.random.default_rng(1)
    for _ in range(20):
        theta = _in_s2(region, rng)
        assert np.allclose(unsqueeze(region, squeeze(region, theta)), theta, atol=1e-10)


@pytest.mark.parametrize("n, m", CASES)
def test_j_and_h_are_the_derivatives_of_d(n, m):
    region, rng = _region(n, m, seed=n + m), np.random.default_rng(2)
    for _ in range(10):
        theta, theta_dot = _in_s2(region, rng), rng.normal(size=n)
        y, J, h = squeeze_terms(region, theta, theta_dot)
        # J against AutoDiffXd of D.
        ad = InitializeAutoDiff(theta).flatten()
        D = squeeze(region, ad)
        np.testing.assert_allclose(ExtractValue(D).flatten(), y, atol=1e-12)
        np.testing.assert_allclose(ExtractGradient(D), J, rtol=1e-9, atol=1e-10)
        # h = d/dt (J theta_dot) along theta_dot: J of an AutoDiffXd theta seeded with it.
        seeded = InitializeAutoDiff(theta, theta_dot.reshape(-1, 1)).flatten()
        _, J_ad, _ = squeeze_terms(region, seeded, theta_dot)
        h_ad = ExtractGradient(J_ad @ theta_dot).flatten()
        np.testing.assert_allclose(h, h_ad, rtol=1e-8, atol=1e-9)
        # det J = f^(m-1) n'(rho) > 0: D is a diffeomorphism of S2 \ S1.
        assert np.linalg.det(J) > 0


def test_a_rank_deficient_region_leaves_the_other_joints_alone():
    region, rng = _region(7, 3, seed=10), np.random.default_rng(3)
    theta = _in_s2(region, rng)
    P = np.linalg.pinv(np.asarray(region.L)) @ np.asarray(region.L)
    moved = squeeze(region, theta) - theta
    assert np.allclose(P @ moved, moved, atol=1e-12)  # only along L's row space
    assert np.linalg.matrix_rank(np.eye(7) - P) == 4


def test_d_is_the_identity_outside_s2_and_joins_it_smoothly():
    region = _region(3, 3, seed=6)
    direction = np.array([1.0, 0.3, -0.2])
    direction /= region.rho(np.asarray(region.theta0) + direction)
    outside = np.asarray(region.theta0) + 1.2 * region.k * direction
    y, J, h = squeeze_terms(region, outside, np.ones(3))
    assert np.array_equal(y, outside) and np.array_equal(J, np.eye(3)) and not h.any()
    edge = np.asarray(region.theta0) + (region.k - 1e-7) * direction
    y, J, _ = squeeze_terms(region, edge, np.ones(3))
    assert np.allclose(y, edge, atol=1e-6) and np.allclose(J, np.eye(3), atol=1e-5)


def test_the_papers_squeeze_is_its_two_dimensional_case():
    hand = PAPER.regions[0]
    region = EllipsoidRegion(theta0=hand.theta0, L=hand.matrix, k=hand.k)  # the generic kernel
    rng = np.random.default_rng(4)
    for _ in range(20):
        theta, theta_dot = _in_s2(region, rng), rng.normal(size=2)
        y, J, h = squeeze_terms(region, theta, theta_dot)
        # The paper's closed form of D: theta0 + nu e_r, with its J and h.
        paper = radial_squeeze_flat(hand, *theta, *theta_dot)
        np.testing.assert_allclose(y, paper[:2], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(J @ theta_dot, paper[2:4], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(J.ravel(), paper[4:8], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(h, paper[8:], rtol=1e-9, atol=1e-10)


def test_inside_s1_and_bad_regions_are_refused():
    region = _region(3, 3, seed=5)
    with pytest.raises(ValueError, match="lies in S1"):
        squeeze(region, np.asarray(region.theta0) + 1e-3)
    with pytest.raises(ScenarioError, match="full row rank"):
        EllipsoidRegion(theta0=(0.0, 0.0, 0.0), L=[[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    with pytest.raises(ScenarioError, match="region.k"):
        EllipsoidRegion(theta0=(0.0, 0.0), L=np.eye(2), k=1.0)


def test_one_region_type_takes_its_shape_one_way_and_knows_the_papers_ellipse():
    from swerve.diagrams.scenario import Scenario
    from swerve.systems.ellipsoid import PAPER_REGION

    assert PAPER_REGION.ellipse == (1.78, 0.42, -1.03)  # exact where given
    by_L = EllipsoidRegion(theta0=PAPER_REGION.theta0, L=PAPER_REGION.matrix)
    np.testing.assert_allclose(by_L.ellipse, PAPER_REGION.ellipse, rtol=1e-12)
    assert EllipsoidRegion(theta0=(0.0, 0.0, 0.0), L=np.eye(3)).ellipse is None
    for shape, key in (
        ({"a": 1.0, "b": 0.5, "phi0": 0.0, "L": np.eye(2)}, "shape one way"),
        ({"a": 1.0, "phi0": 0.0}, "region.b"),
        ({"a": 1e-16, "b": 3.0, "phi0": 0.0}, "region.a"),  # no region
        ({"axes": [[1.0, 0.0]]}, "region.axes"),
    ):
        with pytest.raises(ScenarioError, match=key):
            EllipsoidRegion(theta0=(0.0, 0.0), **shape)
    with pytest.raises(ScenarioError, match="region.theta0.*numbers only"):
        EllipsoidRegion(theta0=(True, 0.0), a=1.0, b=0.5, phi0=0.0)
    with pytest.raises(ScenarioError, match="region.a.*two joints"):
        EllipsoidRegion(theta0=(0.0, 0.0, 0.0), a=1.0, b=0.5, phi0=0.0)
    # A change of form drops the other form, in the API as in a file.
    assert Scenario().replace(**{"region.L": [[1, 0], [0, 2]]}).regions[0].ellipse == (
        1.0,
        0.5,
        0.0,
    )
    by_L = Scenario().replace(**{"region.L": np.eye(2)})
    with pytest.raises(ScenarioError, match="region.b"):  # a alone is not an ellipse
        by_L.replace(**{"region.a": 1.0})


def test_the_polar_maps_centre_is_the_one_both_kernels_use():
    from swerve.systems.composition import PolarMap, Transform
    from swerve.systems.ellipsoid import PAPER_REGION

    paper = Transform([PAPER_REGION])
    assert paper.is_paper and paper.center == PAPER_REGION.theta0
    elsewhere = PolarMap((0.0, 0.5))
    planar = Transform([PAPER_REGION], elsewhere)
    generic = EllipsoidRegion(
        theta0=(*PAPER_REGION.theta0, 0.0), L=np.c_[PAPER_REGION.matrix, [0, 0]]
    )
    assert not planar.is_paper
    theta, theta_dot = (2.0, 0.3), (0.1, -0.2)
    x = planar.terms(*theta, *theta_dot)
    y, J, h = squeeze_terms(generic, [*theta, 0.0], [*theta_dot, 0.0])
    mine = elsewhere.compose(y[:2], (J @ [*theta_dot, 0.0])[:2], J[:2, :2], h[:2])
    np.testing.assert_allclose(x[:2], mine[0], rtol=1e-12)
    np.testing.assert_allclose(np.reshape(x[4:8], (2, 2)), mine[2], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(x[8:], mine[3], rtol=1e-9, atol=1e-12)
    for bad in ("ab", (float("nan"), 0.0), (0.0,), (0.0, 0.0, 0.0)):
        with pytest.raises(ValueError, match="two finite numbers"):
            PolarMap(bad)
