"""Shared fixtures: the paper's experiment, run once per test session (per
xdist worker), and one temporary Swerve cache for the whole test run."""

import inspect
import os
import shutil
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

_CACHE = "SWERVE_CACHE_DIR"


def pytest_configure(config):
    """The run's own cache folder (SWERVE_CACHE_DIR, docs/failure_paths.md):
    made once, by the xdist controller or by a run without xdist, never the
    user's ~/.cache/swerve. The workers, and every command a test starts,
    inherit it through the environment, so a fit made by one is read by the
    others; it is removed when the run ends."""
    if hasattr(config, "workerinput"):  # an xdist worker: the controller made it
        return
    folder = tempfile.mkdtemp(prefix="swerve-test-cache-")
    config._swerve_cache = (folder, os.environ.get(_CACHE))
    os.environ[_CACHE] = folder


def pytest_unconfigure(config):
    made = getattr(config, "_swerve_cache", None)
    if made is None:
        return
    folder, before = made
    shutil.rmtree(folder, ignore_errors=True)
    if before is None:
        os.environ.pop(_CACHE, None)
    else:
        os.environ[_CACHE] = before


def pytest_collection_modifyitems(config, items):
    """Under xdist (--dist loadgroup), the tests that share a module's fixture
    (a module- or class-scoped one: a fit, the scenes) run on one worker, so
    that it is computed once; those that use the suite's session fixtures
    (paper_runs, paper_report: the report's tests use both) run on one worker
    too. Every other test goes where a worker is free. Groups are handed out
    first, the largest first (xdist orders them by their number of tests), so
    a long group does not start last. A test that uses several module
    fixtures goes with the first by name."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        shared = [
            (d.scope, name)
            for name in info.names_closure
            for d in info.name2fixturedefs.get(name, ())[-1:]
            if d.scope != "function" and _ours(d) and name not in _FREE
        ]
        module = [name for scope, name in shared if scope in ("module", "class", "package")]
        if module:
            item.add_marker(pytest.mark.xdist_group(f"{item.module.__name__}.{min(module)}"))
        elif shared:
            item.add_marker(pytest.mark.xdist_group("session fixtures"))


_FREE = {"the_checkout_is_left_clean", "the_cache_is_the_runs_own"}
"""The suite's session fixtures that cost nothing: they group no tests."""


def _ours(fixturedef) -> bool:
    """A fixture of the suite's (tests/), not of pytest's or a plugin's."""
    return Path(inspect.getfile(fixturedef.func)).resolve().parent == _TESTS


_TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def paper_runs():
    """The paper's experiment, 6 s, in each variant, through the simulation API."""
    from swerve.diagrams.run import simulate
    from swerve.diagrams.variants import VARIANTS

    return {variant: simulate(variant=variant) for variant in VARIANTS}


@pytest.fixture(scope="session")
def paper_report(tmp_path_factory):
    """``swerve paper`` as a user runs it, once: (its folder, the finished
    command). Read only: a test that changes a report makes its own."""
    from cli_runner import swerve

    out = tmp_path_factory.mktemp("report") / "paper"
    done = swerve("paper", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out, done


@pytest.fixture(scope="session", autouse=True)
def the_checkout_is_left_clean():
    """The suite writes nothing into the checkout: every test that runs a
    command that writes (results/, failed traces) runs it in a folder of its own."""
    results = Path(__file__).resolve().parent.parent / "results"
    before = results.exists()
    yield
    assert before or not results.exists(), f"a test left {results} behind"


@pytest.fixture(scope="session", autouse=True)
def the_cache_is_the_runs_own():
    """Every test reads and writes the run's temporary cache, not the user's."""
    folder = os.environ.get(_CACHE, "")
    assert Path(folder).name.startswith("swerve-test-cache-"), folder
    yield
