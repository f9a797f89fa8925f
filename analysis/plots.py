"""The traces' figures (the paper's Figures 5 and 6, clearance, time scales,
torques) and what every figure shares, drawn with matplotlib; the paper's
joint-space and work-space Figures 4, 7 and 8 are swerve.analysis.paper_figures'.

Every figure function takes the runs (``{variant: SimulationResult}``) and
what else it needs, draws into the caller's axes (``ax=``; ``fig=`` for the
figures of several axes, one per joint or per panel) or, when given none,
into a new figure, and returns the matplotlib Figure drawn into. Writing a
file is the caller's: save_figure saves one as the report's PNGs are saved.

The figures are ``matplotlib.figure.Figure`` objects made directly, never
through pyplot, and nothing here sets a backend: importing this module leaves
the user's backend alone (a notebook's inline one, a desktop's window), a
figure drawn here is in no pyplot registry (so a long run of sweeps or benches
keeps none alive and none needs closing), and saving needs no backend at all
(``Figure.savefig`` draws a PNG with the Agg canvas). To draw into a pyplot
window, pass axes or a figure made with pyplot.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from swerve.diagrams.scenario import Obstacle, Scenario
from swerve.diagrams.scene import link_radius
from swerve.diagrams.swerve_diagram import SwerveDiagram

COLORS = {
    "none": "tab:red",
    "feedforward": "tab:orange",
    "full": "tab:blue",
    "governed": "tab:purple",
}
LINESTYLES = {"none": "-", "feedforward": "-.", "full": "-", "governed": "--"}
"""Variants whose lines overlap (none and feedforward, full and governed) are
told apart by style as well as colour; the paper draws one dash-dot."""
LABELS = {
    "none": "no time scaling",
    "feedforward": "feedforward (eta) only",
    "full": "full (eta, s1, s2)",
    "governed": "governed (eta, rate-governed s)",
}
REFERENCE_COLOR = "0.35"
AVOIDANCE_COLOR = "tab:green"
DPI = 110


def save_figure(fig: Figure, path) -> Path:
    """Writes ``fig`` to ``path`` as the report's figures are written (DPI,
    cropped to what is drawn, so that legends placed outside stay in) and
    releases it (a pyplot figure is closed); returns the path."""
    path = Path(path)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    if fig.canvas.manager is not None:  # made with pyplot: drop it from pyplot's registry
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path


def _axes(ax, figsize):
    """``ax``, or the axes of a new Figure of ``figsize``; and whether it is new."""
    if ax is not None:
        return ax, False
    return Figure(figsize=figsize).subplots(), True


def _grid(fig, figsize, *shape, **kwargs):
    """``fig`` (a Figure or SubFigure, empty), or a new Figure of ``figsize``,
    with a grid of axes of ``shape``; and whether the figure is new."""
    created = fig is None
    if created:
        fig = Figure(figsize=figsize)
    return fig, fig.subplots(*shape, **kwargs), created


def _done(fig, created: bool) -> Figure:
    """The root Figure of ``fig`` (a Figure or SubFigure), laid out tight if
    it was made here (the caller's own figure keeps the caller's layout)."""
    root = fig.figure  # a Figure's is itself, a SubFigure's is the root
    if created:
        root.tight_layout()
    return root


def link_segments(swerve: SwerveDiagram, thetas) -> np.ndarray:
    """The links' centre lines (capsule axes) in the plane at each pose.

    Returns an array of shape (len(thetas), links, 2 ends, 2 coordinates).
    """
    return link_segments_3d(swerve, thetas)[..., :2]


def link_segments_3d(swerve: SwerveDiagram, thetas) -> np.ndarray:
    """The links' centre lines (capsule and cylinder axes) in the world at
    each pose, posed with the plant (any arm: the capsules and cylinders of
    every body of the arm, e.g. the Panda's collision model of spheres and
    cylinders).

    Returns an array of shape (len(thetas), links, 2 ends, 3 coordinates).
    """
    from pydrake.geometry import Capsule, Cylinder

    plant = swerve.plant
    inspector = swerve.scene_graph.model_inspector()
    context = plant.CreateDefaultContext()
    capsules = []
    for index in plant.GetBodyIndices(swerve.arm):
        body = plant.get_body(index)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(geometry_id)
            if isinstance(shape, (Capsule, Cylinder)):
                capsules.append((body, inspector.GetPoseInFrame(geometry_id), shape.length()))
    out = np.empty((len(thetas), len(capsules), 2, 3))
    for i, theta in enumerate(thetas):
        plant.SetPositions(context, swerve.arm, theta)
        for j, (body, X_BG, length) in enumerate(capsules):
            X_WG = plant.EvalBodyPoseInWorld(context, body) @ X_BG
            for k, z in enumerate((-0.5 * length, 0.5 * length)):
                out[i, j, k] = X_WG @ np.array([0.0, 0.0, z])
    return out


def obstacle_outline(obstacle: Obstacle, pad: float = 0.0, n: int = 720) -> np.ndarray:
    """An obstacle's outline in the plane, grown by ``pad`` (the links'
    capsule radius gives the padded region (34) the link centre lines must
    stay out of), as an (n, 2) closed polygon."""
    c = np.asarray(obstacle.center, dtype=float)[:2]
    angles = np.linspace(0.0, 2 * math.pi, n)
    if obstacle.shape in ("cylinder", "sphere"):
        radius = obstacle.radius + pad
        return c + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    # A box grown by pad: its corners joined by quarter circles of radius pad.
    hx, hy = 0.5 * np.asarray(obstacle.size, dtype=float)[:2]
    yaw = obstacle.yaw
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    points = []
    for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        arc = np.linspace(k * math.pi / 2, (k + 1) * math.pi / 2, max(2, n // 4))
        corner = np.array([sx * hx, sy * hy])
        points.append(corner + pad * np.column_stack([np.cos(arc), np.sin(arc)]))
    polygon = np.vstack(points + [points[0][:1]])
    return c + polygon @ R.T


def padded_outlines(scenario: Scenario) -> np.ndarray:
    """Every obstacle's padded outline (34), stacked: what a view must hold."""
    pad = link_radius(scenario)
    return np.vstack([obstacle_outline(o, pad) for o in scenario.obstacles])


def featured(runs) -> str:
    """The variant the single-run figures show: full (the paper's), or
    governed where full does not run (several regions)."""
    from swerve.diagrams.variants import CONTROLLERS

    for wanted in ("paper_scales", "governed"):
        for variant in runs:
            if getattr(CONTROLLERS[variant], wanted):
                return variant
    return next(iter(runs))


def _vmax_band(ax, vmax):
    ax.axhspan(
        -vmax, vmax, color="tab:green", alpha=0.08, label=f"|rate| <= V_max = {vmax:g} rad/s"
    )
    for v in (-vmax, vmax):
        ax.axhline(v, color="tab:green", lw=1, ls="--")


def _num_joints(runs) -> int:
    """The joints of the runs' arm."""
    return next(iter(runs.values())).traces["theta"].shape[1]


def _polar(runs) -> bool:
    """Whether the runs' psi has the polar output map: the paper's figures,
    laid out as the paper's (legends inside the axes)."""
    scenario = next(iter(runs.values())).scenario
    return scenario is not None and scenario.polar


def _tall(figsize, panels: int) -> tuple[float, float]:
    """``figsize`` (drawn for two panels), taller by half its height per panel beyond two."""
    width, height = figsize
    return width, height * max(panels, 2) / 2


def _per_joint_figure(fig, runs, trace, ylabel, title, *, peak_format, legend, figsize, band=None):
    """One panel per joint of ``trace`` against time, the variants overlaid."""
    n = _num_joints(runs)
    fig, axes, created = _grid(fig, _tall(figsize, n), n, 1, sharex=True, squeeze=False)
    axes = axes[:, 0]
    for j, ax in enumerate(axes):
        if band is not None:
            _vmax_band(ax, band)
        for variant, run in runs.items():
            peak = np.abs(run.traces[trace][:, j]).max()
            ax.plot(
                run.traces["t"],
                run.traces[trace][:, j],
                color=COLORS[variant],
                ls=LINESTYLES[variant],
                lw=1.3,
                label=f"{LABELS[variant]} (peak {peak:{peak_format}})",
            )
        ax.set_ylabel(ylabel.format(j + 1))
        if _polar(runs):  # the paper's figures, as they were
            ax.legend(loc=legend, fontsize=8)
        else:
            _spread_scale(ax, runs, trace, j, band)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    return _done(fig, created)


SPREAD = 20.0
"""Where the variants' peaks in a panel differ by more than this factor (a
run that blows up beside one that does not), the panel of an arm of more
than two joints is clipped to what the runs reach 98 % of the time, so
that every run stays readable (the legend gives each peak)."""


def _spread_scale(ax, runs, trace, j, band=None) -> None:
    """Clips a panel whose peaks differ by more than SPREAD: to 1.3 times the
    largest of the runs' 98th percentiles of |value| over time (resampled
    uniformly, so that the short steps around a spike do not count more)."""
    peaks = [np.abs(run.traces[trace][:, j]).max() for run in runs.values()]
    small = max(min(peaks), band or 0.0)
    if not (small > 0 and max(peaks) > SPREAD * small):
        return
    usual = []
    for run in runs.values():
        t = run.traces["t"]
        grid = np.linspace(t[0], t[-1], 4000)
        usual.append(np.percentile(np.abs(np.interp(grid, t, run.traces[trace][:, j])), 98.0))
    limit = 1.3 * max(small, *usual)
    if limit < max(peaks):
        ax.set_ylim(-limit, limit)
        ax.set_ylabel(f"{ax.get_ylabel()}\nclipped at +-{limit:.3g}")


def figure5_joint_rates(runs, vmax, *, fig=None) -> Figure:
    """Joint rates against time, every variant, the V_max band.

    One axes per joint, so it takes ``fig=`` (an empty Figure or SubFigure
    to draw into; a new 10 x 6.5 in Figure when None, 3.25 in taller per
    joint beyond two) and returns the Figure.
    """
    return _per_joint_figure(
        fig,
        runs,
        "theta_dot",
        "theta{} rate (rad/s)",
        "Figure 5: joint rates",
        peak_format=".2f",
        legend="lower left",
        figsize=(10, 6.5),
        band=vmax,
    )


def figure6_joint_angles(runs, t_ref, reference, *, fig=None) -> Figure:
    """Joint angles against time, every variant, the reference and the
    avoidance trajectory of the full variant.

    One axes per joint, so it takes ``fig=`` (an empty Figure or SubFigure
    to draw into; a new 10 x 6.5 in Figure when None, 3.25 in taller per
    joint beyond two) and returns the Figure.
    """
    n = _num_joints(runs)
    fig, axes, created = _grid(fig, _tall((10, 6.5), n), n, 1, sharex=True, squeeze=False)
    axes = axes[:, 0]
    shown = featured(runs)
    full = runs.get(shown)
    for j, ax in enumerate(axes):
        ax.plot(t_ref, reference[:, j], ":", color="tab:purple", lw=1.5, label="reference (38)")
        if full is not None:
            ax.plot(
                full.traces["t"],
                full.traces["theta_d"][:, j],
                "--",
                color=AVOIDANCE_COLOR,
                lw=1.5,
                label=f"avoidance trajectory psi^-1(x_ref), {shown}",
            )
        for variant, run in runs.items():
            ax.plot(
                run.traces["t"],
                run.traces["theta"][:, j],
                color=COLORS[variant],
                ls=LINESTYLES[variant],
                lw=1.3,
                label=LABELS[variant],
            )
        ax.set_ylabel(f"theta{j + 1} (rad)")
        ax.grid(alpha=0.3)
    if _polar(runs):
        axes[0].legend(loc="upper left", fontsize=8)
    else:  # beside the panels, on none of the n curves
        axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Figure 6: joint angles")
    return _done(fig, created)


def clearance_figure(runs, *, ax=None) -> Figure:
    """The geometry query's signed distance against time.

    One axes: draws into ``ax`` (a new 10 x 4.5 in Figure when None) and
    returns its Figure.
    """
    ax, created = _axes(ax, (10, 4.5))
    any_run = next(iter(runs.values()))
    ax.plot(
        any_run.traces["t"],
        any_run.traces["reference_clearance"],
        ":",
        color="tab:purple",
        lw=1.5,
        label=(
            "reference (38) followed exactly "
            f"(min {any_run.traces['reference_clearance'].min():.3f} m)"
        ),
    )
    for variant, run in runs.items():
        ax.plot(
            run.traces["t"],
            run.traces["clearance"],
            color=COLORS[variant],
            ls=LINESTYLES[variant],
            lw=1.3,
            label=f"{LABELS[variant]} (min {run.traces['clearance'].min():.4f} m)",
        )
    ax.axhline(0, color="k", lw=1)
    ax.axhspan(ax.get_ylim()[0], 0, color="tab:red", alpha=0.08, label="collision")
    ax.set(
        xlabel="t (s)",
        ylabel="clearance (m)",
        title="Signed distance between the arm and the obstacle",
    )
    if _polar(runs):
        ax.legend(loc="upper right", fontsize=8)
    else:  # below the axes, on no curve
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2, fontsize=8)
    ax.grid(alpha=0.3)
    return _done(ax.figure, created)


def _feedback_scales(ax, runs):
    """s1 and s2 of the full variant, s1 = s2 of the governed one."""
    full = runs.get("full")
    if full is not None:
        for j, style in enumerate(("-", "--")):
            ax.plot(
                full.traces["t"],
                full.traces["s_feedback"][:, j],
                style,
                color=COLORS["full"],
                lw=1.3,
                label=f"s{j + 1}, full (max {full.traces['s_feedback'][:, j].max():.2f})",
            )
    governed = runs.get("governed")
    if governed is not None:
        names = [f"s{j + 1}" for j in range(governed.traces["s_feedback"].shape[1])]
        same = " = ".join(names if len(names) <= 4 else [names[0], "...", names[-1]])
        ax.plot(
            governed.traces["t"],
            governed.traces["s_feedback"][:, 0],
            LINESTYLES["governed"],
            color=COLORS["governed"],
            lw=1.3,
            label=f"{same}, governed (max {governed.traces['s_feedback'][:, 0].max():.2f})",
        )


def time_scales_figure(runs, *, fig=None) -> Figure:
    """s (eta) for the variants that use it, s1 and s2 for the full variant
    (two joints only), the governed variant's one feedback scale (s1 = ... = sn).

    Two axes, one above the other (s; s1 and s2), so it takes ``fig=`` (an
    empty Figure or SubFigure to draw into; a new 10 x 6 in Figure when
    None) and returns the Figure.
    """
    fig, axes, created = _grid(fig, (10, 6), 2, 1, sharex=True)
    for variant, run in runs.items():
        axes[0].plot(
            run.traces["t"],
            run.traces["s"],
            color=COLORS[variant],
            ls=LINESTYLES[variant],
            lw=1.3,
            label=f"s, {LABELS[variant]} (max {run.traces['s'].max():.3f})",
        )
    axes[0].set(ylabel="s = dt/dtau")
    _feedback_scales(axes[1], runs)
    axes[1].set(ylabel="s_i = dt/dtau_i", xlabel="t (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    if _polar(runs):
        fig.suptitle("Time-scale factors: feedforward s (19), feedback s1, s2 (28)-(29)")
    else:  # the paper's s1, s2 are for two joints; the governed scale is one for all
        fig.suptitle("Time-scale factors: feedforward s (19), the governed feedback scale")
    return _done(fig, created)


def torques_figure(runs, *, fig=None) -> Figure:
    """Joint torques against time.

    One axes per joint, so it takes ``fig=`` (an empty Figure or SubFigure
    to draw into; a new 10 x 6 in Figure when None, 3 in taller per joint
    beyond two) and returns the Figure.
    """
    return _per_joint_figure(
        fig,
        runs,
        "torque",
        "tau{} (N m)",
        "Joint torques (27)",
        peak_format=".1f",
        legend="upper right",
        figsize=(10, 6),
    )
