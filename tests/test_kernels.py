"""The compiled kernels (swerve.systems.jit) against the functions as written.

Each kernel is compiled by numba and also kept as written (``.py_func``); on
random inputs, seeded, over the region's inside and outside of S2, the 2 x 2
kernels must give the very same floats (so the paper's golden figures,
test_golden, do not move with the compilation) and the n-joint ones agree to
1e-12 (relative, and absolute for zeros: BLAS sums the products of matrices
in its own order).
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
    """The 2 x 2 kernels give the very floats the functions as written give
    (swerve.systems.jit says why): equal, not close."""
    for args in draws:
        got, expected = kernel(*args), kernel.py_func(*args)
        got, expected = np.atleast_1d(got).astype(float), np.atleast_1d(expected).astype(float)
        np.testing.assert_array_equal(got, expected, err_msg=str(args))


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
    draws = []
    for phi, nu in _polar_draws(rng, reg, SAMPLES):
        radius = region.r_of_nu_kernel(*reg.planar[2:], phi, nu)
        draws.append((reg.k, reg.a2, nu, radius, *rng.normal(size=2) * 2, 0.3, 0.5))
    _agree(scaling.feedback_kernel, draws)
    _agree(scaling.alpha_kernel, [d[:4] for d in draws])


def test_the_governed_scale_compiled_agrees_with_as_written():
    rng = np.random.default_rng(3)
    draws = []
    for _ in range(SAMPLES):
        J = rng.normal(size=(2, 2)) + 2 * np.eye(2)
        x_dot = rng.normal(size=2) * rng.choice([0.1, 1.0, 3.0])
        draws.append((*x_dot, *J.ravel(), *rng.normal(size=2), 1.5, 8, 1.0))
    _agree(scaling.governed_kernel, draws)
    _agree(
        scaling.governed_pair_kernel,
        [(*rng.normal(size=2), 1.2, 8, 1.0, 1 - 1e-9) for _ in range(SAMPLES)],
    )


def test_the_squeeze_in_n_joints_compiled_agrees_with_as_written():
    from swerve.systems.ellipsoid import normalised_squeeze
    from swerve.systems.n_joint_kernels import inverse_rate_kernel, squeeze_kernel, unsqueeze_kernel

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
    from swerve.systems.n_joint_kernels import acceleration_kernel, governed_kernel_n

    rng = np.random.default_rng(5)
    for n in (3, 7):
        for _ in range(300):
            J = np.eye(n) + 0.3 * rng.normal(size=(n, n))
            B = np.eye(n) + 0.2 * rng.normal(size=(n, n))
            x_dot, h, v, a = (rng.normal(size=n) for _ in range(4))
            for kernel, args in (
                (governed_kernel_n, (x_dot * rng.choice([0.1, 1.0]), J, h, 1.5, 8, 1.0, 1 - 1e-9)),
                (acceleration_kernel, (v, a, B, J, h)),
            ):
                for got, expected in zip(kernel(*args), kernel.py_func(*args), strict=True):
                    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def _kernel_crossings(sources: dict) -> tuple[dict, list]:
    """(each kernel's module by name, the calls from a kernel to another
    module's kernel) in ``sources`` (module name: source text)."""
    import ast

    kernels, trees = {}, {}
    for module, text in sources.items():
        trees[module] = ast.parse(text)
        for node in trees[module].body:
            if isinstance(node, ast.FunctionDef) and any(
                isinstance(d, ast.Name) and d.id == "kernel" for d in node.decorator_list
            ):
                kernels[node.name] = module
    crossing = []
    for module, tree in trees.items():
        for node in tree.body:
            if not (isinstance(node, ast.FunctionDef) and kernels.get(node.name) == module):
                continue
            for call in ast.walk(node):
                if isinstance(call, ast.Call) and isinstance(call.func, ast.Name):
                    home = kernels.get(call.func.id)
                    if home is not None and home != module:
                        crossing.append(f"{module}.{node.name} calls {home}.{call.func.id}")
    return kernels, crossing


def test_a_kernel_calls_only_kernels_of_its_own_module():
    """numba's on-disk cache of a kernel is renewed when its own file changes,
    not when the file of a kernel it calls does: a kernel that called another
    module's kernel would keep running that kernel's old code after an edit.
    So a kernel calls kernels of its own module only (found by reading each
    module of swerve.systems; the check itself is tried on a planted pair)."""
    from pathlib import Path

    planted = {
        "a": "@kernel\ndef f(x):\n    return x\n",
        "b": "@kernel\ndef g(x):\n    return f(x) + h(x)\n\n@kernel\ndef h(x):\n    return x\n",
    }
    assert _kernel_crossings(planted)[1] == ["b.g calls a.f"]
    folder = Path(jit.__file__).parent
    kernels, crossing = _kernel_crossings(
        {path.stem: path.read_text() for path in sorted(folder.glob("*.py"))}
    )
    assert len(kernels) >= 15, sorted(kernels)
    assert not crossing, crossing
