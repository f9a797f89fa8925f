"""Shared fixtures: the paper's experiment, run once per test session."""

import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def paper_runs():
    """The paper's experiment, 6 s, in each variant, through the simulation API."""
    from swerve.diagrams.run import simulate
    from swerve.diagrams.variants import VARIANTS

    return {variant: simulate(variant=variant) for variant in VARIANTS}


@pytest.fixture(scope="session", autouse=True)
def the_checkout_is_left_clean():
    """The suite writes nothing into the checkout: every test that runs a
    command that writes (results/, failed traces) runs it in a folder of its own."""
    results = Path(__file__).resolve().parent.parent / "results"
    before = results.exists()
    yield
    assert before or not results.exists(), f"a test left {results} behind"
