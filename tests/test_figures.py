"""The figure functions return figures: a new one, or the caller's they drew
into, and importing them leaves matplotlib's backend alone."""

import inspect
import os
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

from swerve.analysis import paper_figures, plots


@pytest.fixture(scope="module")
def short():
    """Two short runs of the paper's experiment and what the figures need beside them."""
    from swerve.analysis.joint_space import measure_joint_space_obstacle
    from swerve.diagrams.run import simulate
    from swerve.diagrams.scenario import PAPER
    from swerve.diagrams.swerve_diagram import make_swerve_diagram

    runs = {v: simulate(PAPER, variant=v, duration=1.0) for v in ("full", "governed")}
    t = runs["full"].traces["t"]
    return {
        "scenario": PAPER,
        "runs": runs,
        "obstacle": measure_joint_space_obstacle(PAPER, grid=61),
        "swerve": make_swerve_diagram(PAPER, variant="full", log_period=None),
        "t": t,
        "reference": np.array([PAPER.path().value(x) for x in t]),
        "reference_clearance": runs["full"].traces["reference_clearance"],
    }


# name: (the keyword it draws into, how to call it from `short`)
FIGURES = {
    "figure4_joint_space": ("fig", lambda d: (d["scenario"], d["obstacle"], d["reference"])),
    "figure4_workspace": (
        "ax",
        lambda d: (d["scenario"], d["swerve"], d["t"], d["reference"], d["reference_clearance"]),
    ),
    "figure5_joint_rates": ("fig", lambda d: (d["runs"], d["scenario"].control.vmax)),
    "figure6_joint_angles": ("fig", lambda d: (d["runs"], d["t"], d["reference"])),
    "figure7_phi_r": ("ax", lambda d: (d["scenario"], d["runs"], d["reference"])),
    "figure8_workspace": ("ax", lambda d: (d["scenario"], d["swerve"], d["runs"])),
    "clearance_figure": ("ax", lambda d: (d["runs"],)),
    "time_scales_figure": ("fig", lambda d: (d["runs"],)),
    "torques_figure": ("fig", lambda d: (d["runs"],)),
}


def test_every_public_figure_function_is_listed_and_takes_no_path():
    # The public functions of plots and paper_figures that return a Figure
    # (save_figure takes one).
    drawn = {
        name: function
        for module in (plots, paper_figures)
        for name, function in vars(module).items()
        if inspect.isfunction(function) and function.__module__ == module.__name__
        if not name.startswith("_") and function.__annotations__.get("return") == "Figure"
    }
    assert set(drawn) == set(FIGURES)
    for name, function in drawn.items():
        parameters = inspect.signature(function).parameters
        assert "path" not in parameters, name
        keyword = FIGURES[name][0]
        assert parameters[keyword].kind is inspect.Parameter.KEYWORD_ONLY, name
        assert parameters[keyword].default is None, name


def _figure(name: str):
    return getattr(paper_figures, name, None) or getattr(plots, name)


@pytest.mark.parametrize("name", FIGURES)
def test_a_new_figure_is_returned_and_saved(name, short, tmp_path):
    _, args = FIGURES[name]
    fig = _figure(name)(*args(short))
    assert isinstance(fig, Figure)
    assert fig.axes and all(ax.has_data() for ax in fig.axes)
    path = plots.save_figure(fig, tmp_path / f"{name}.png")
    assert path == tmp_path / f"{name}.png" and path.stat().st_size > 10000


@pytest.mark.parametrize("name", [n for n, (kw, _) in FIGURES.items() if kw == "ax"])
def test_draws_into_the_callers_axes(name, short):
    mine = Figure()
    axes = mine.subplots(1, 2)
    _, args = FIGURES[name]
    assert _figure(name)(*args(short), ax=axes[1]) is mine
    assert axes[1].lines and not axes[0].has_data()


@pytest.mark.parametrize("name", [n for n, (kw, _) in FIGURES.items() if kw == "fig"])
def test_draws_into_the_callers_subfigure(name, short):
    mine = Figure()
    left, right = mine.subfigures(1, 2)
    left.subplots().plot([0, 1], [0, 1])
    _, args = FIGURES[name]
    assert _figure(name)(*args(short), fig=right) is mine
    assert len(left.axes) == 1 and len(right.axes) >= 2
    assert all(ax.lines for ax in right.axes)


def test_a_pyplot_figure_is_released_when_saved(short, tmp_path):
    import matplotlib.pyplot as plt

    fig = plt.figure()
    plots.clearance_figure(short["runs"], ax=fig.subplots())
    assert plt.fignum_exists(fig.number)
    plots.save_figure(fig, tmp_path / "c.png")
    assert not plt.fignum_exists(fig.number)


def test_importing_the_figures_sets_no_backend():
    # The backend chosen before the import (none with MPLBACKEND unset and no
    # matplotlibrc choosing one) is the one after it: matplotlib.use("Agg") at
    # import chose agg; and pyplot (its global state) is not even imported.
    code = (
        "import matplotlib\n"
        "before = matplotlib.rcParams._get_backend_or_none()\n"
        "import swerve.analysis.plots, swerve.analysis.report\n"
        "import swerve.analysis.sweep, swerve.analysis.bench\n"
        "import sys\n"
        "print(before, matplotlib.rcParams._get_backend_or_none(),"
        " 'matplotlib.pyplot' in sys.modules)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    before, after, pyplot = done.stdout.split()
    assert after == before and pyplot == "False"
