"""The compiled kernels (swerve.systems.jit) against the functions as written.

Each kernel is compiled by numba and also kept as written (``.py_func``); on
random inputs, seeded, over the region's inside and outside of S2, the two
must agree to 1e-12 (relative, and absolute for zeros). numba keeps IEEE
semantics (no fast-math), so they agree to the bit in practice, and the paper's
golden figures (test_golden) are unchanged by the compilation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swerve.diagrams import PAPER
from swerve.systems import jit, region, scaling
from swerve.systems.ellipsoid import EllipsoidRegion

REGIONS = (
    PAPER.regions[0],
    EllipsoidRegion(theta0=(0.3, -0.4), a=0.2, b=0.5, phi0=0.7, k=1.6),
)
SAMPLES = 3000


def _agree(kernel, draws):
    worst = 0.0
    for args in draws:
        got, expected = kernel(*args), kernel.py_func(*args)
        got, expected = np.atleast_1d(got).astype(float), np.atleast_1d(expected).astype(float)
        assert got.shape == expected.shape
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12, err_msg=str(args))
        worst = max(worst, float(np.max(np.abs(got - expected), initial=0.0)))
    return worst


def _polar_draws(rng, reg, count):
    """(phi, nu or r) about the region's centre, inside and outside S2."""
    for _ in range(count):
        phi = rng.uniform(-math.pi, math.pi)
        yield phi, rng.uniform(0.05, 1.6) * reg.k * region.mu(reg, phi)


def test_the_kernels_are_compiled_where_numba_is_installed():
    pytest.importorskip("numba")
    if not jit.COMPILED:
        pytest.skip("SWERVE_JIT=0: the kernels run as written")
    for kernel in (region.psi_kernel, region.inverse_kernel, scaling.feedback_kernel):
        assert kernel is not kernel.py_func and hasattr(kernel, "signatures")


@pytest.mark.parametrize("reg", REGIONS, ids=("paper", "other"))
def test_psi_and_its_inverse_compiled_agree_with_as_written(reg):
    rng = np.random.default_rng(1)
    p = reg.planar
    draws = []
    for phi, r in _polar_draws(rng, reg, SAMPLES):
        q = (reg.theta0[0] + r * math.cos(phi), reg.theta0[1] + r * math.sin(phi))
        draws.append((*p, *q, *rng.normal(size=2) * 2))
    _agree(region.psi_kernel, draws)
    inverse = [(*p, phi, nu, *rng.normal(size=2)) for phi, nu in _polar_draws(rng, reg, SAMPLES)]
    _agree(region.inverse_kernel, inverse)
    _agree(region.r_of_nu_kernel, [(*p[2:], phi, nu) for phi, nu, *_ in [d[7:] for d in inverse]])


@pytest.mark.parametrize("reg", REGIONS, ids=("paper", "other"))
def test_the_feedback_scales_compiled_agree_with_as_written(reg):
    rng = np.random.default_rng(2)
    draws = [
        (*reg.planar[2:], phi, nu, *rng.normal(size=2) * 2, 0.3, 0.5)
        for phi, nu in _polar_draws(rng, reg, SAMPLES)
    ]
    _agree(scaling.feedback_kernel, draws)
    _agree(scaling.alpha_kernel, [d[:7] for d in draws])


def test_the_governed_scale_compiled_agrees_with_as_written():
    rng = np.random.default_rng(3)
    draws = []
    for _ in range(SAMPLES):
        J = rng.normal(size=(2, 2)) + 2 * np.eye(2)
        x_dot = rng.normal(size=2) * rng.choice([0.1, 1.0, 3.0])
        draws.append((*x_dot, *J.ravel(), *rng.normal(size=2), 1.5, 8, 1.0))
    _agree(scaling.governed_kernel, draws)
    _agree(scaling.governed_scale, [(*rng.normal(size=2), 1.2) for _ in range(SAMPLES)])


def test_the_squeeze_in_n_joints_compiled_agrees_with_as_written():
    from swerve.systems.ellipsoid import (
        inverse_rate_kernel,
        normalised_squeeze,
        squeeze_kernel,
        unsqueeze_kernel,
    )

    rng = np.random.default_rng(4)
    for rank, n in ((2, 7), (3, 3), (1, 4)):
        L = rng.normal(size=(rank, n))
        reg = EllipsoidRegion(theta0=tuple(rng.normal(size=n)), L=tuple(map(tuple, L)), k=1.8)
        shape = (reg._theta0, reg._L, reg._P)
        inside = 0
        for _ in range(400):
            theta = reg._theta0 + rng.normal(size=n) * 0.5
            rho = float(reg.rho(theta))
            if not 1.0 < rho < reg.k:
                continue
            inside += 1
            rate = rng.normal(size=n)
            normal = normalised_squeeze(reg, rho)
            for got, expected in zip(
                squeeze_kernel(*shape, theta, rate, rho, *normal),
                squeeze_kernel.py_func(*shape, theta, rate, rho, *normal),
                strict=True,
            ):
                np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
            args = (*shape, reg.k, reg.a2, theta)
            np.testing.assert_allclose(
                unsqueeze_kernel(*args), unsqueeze_kernel.py_func(*args), rtol=1e-12, atol=1e-12
            )
            for got, expected in zip(
                inverse_rate_kernel(*args, rate),
                inverse_rate_kernel.py_func(*args, rate),
                strict=True,
            ):
                np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_the_governed_scale_and_the_acceleration_in_n_joints_compiled_agree():
    from swerve.systems.control import _acceleration_kernel

    rng = np.random.default_rng(5)
    for n in (3, 7):
        for _ in range(300):
            J = np.eye(n) + 0.3 * rng.normal(size=(n, n))
            B = np.eye(n) + 0.2 * rng.normal(size=(n, n))
            x_dot, h, v, a = (rng.normal(size=n) for _ in range(4))
            for kernel, args in (
                (scaling.governed_kernel_n, (x_dot * rng.choice([0.1, 1.0]), J, h, 1.5, 8, 1.0)),
                (_acceleration_kernel, (v, a, B, J, h)),
            ):
                for got, expected in zip(kernel(*args), kernel.py_func(*args), strict=True):
                    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
