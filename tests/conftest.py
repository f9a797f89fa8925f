"""Shared fixtures: the paper's experiment, run once per test session."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def paper_runs():
    """The paper's experiment, 6 s, in each variant, through the simulation API."""
    from swerve.diagrams.run import simulate
    from swerve.diagrams.variants import VARIANTS

    return {variant: simulate(variant=variant) for variant in VARIANTS}
