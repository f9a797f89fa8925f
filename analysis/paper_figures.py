"""The paper's figures of where the arm goes: Figure 4 (the obstacle and the
region in joint space, and the reference in the work space), Figure 7 (the
paths in the paper's (phi, r) coordinates about theta0) and Figure 8 (the tip's
paths in the work space), for the paper's planar arm of two joints.

They follow swerve.analysis.plots's rules (the caller's axes or a new
Figure, never pyplot, nothing saved); the figures of any arm's traces are
there, and those of an n-joint arm in swerve.analysis.arm_figures.
"""

from __future__ import annotations

import math

import matplotlib
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from swerve.analysis.joint_space import JointSpaceObstacle
from swerve.analysis.plots import (
    AVOIDANCE_COLOR,
    COLORS,
    LABELS,
    LINESTYLES,
    _axes,
    _done,
    _grid,
    featured,
    link_segments,
    obstacle_outline,
    padded_outlines,
)
from swerve.diagrams.scenario import Scenario
from swerve.diagrams.scene import link_radius
from swerve.diagrams.swerve_diagram import SwerveDiagram
from swerve.systems.region import mu, psi0


def _draw_obstacle(ax, scenario: Scenario):
    pad = link_radius(scenario)
    several = len(scenario.obstacles) > 1
    for i, obstacle in enumerate(scenario.obstacles):
        ax.add_patch(
            Polygon(
                obstacle_outline(obstacle),
                closed=True,
                color="0.2",
                zorder=3,
                label=("obstacles" if several else "obstacle") if i == 0 else None,
            )
        )
        outline = obstacle_outline(obstacle, pad)
        ax.plot(
            outline[:, 0],
            outline[:, 1],
            "--",
            color="0.2",
            zorder=3,
            label=f"padded region (34): grown by {pad:.2f} m" if i == 0 else None,
        )
        if several:
            ax.annotate(f"{i}", obstacle.center, color="w", ha="center", va="center", zorder=4)


def _finish_workspace(ax, created, title, swerve: SwerveDiagram | None = None) -> Figure:
    """Axes and legend of an (x, y) work-space figure: the limits hold the
    arm's reach (read from the model) and the padded obstacle."""
    if swerve is not None:
        from swerve.diagrams.swerve_diagram import arm_reach

        reach = arm_reach(swerve)
        outline = padded_outlines(swerve.scenario)
        lo = np.minimum(outline.min(axis=0), -reach) - 0.05
        hi = np.maximum(outline.max(axis=0), reach) + 0.05
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]))
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.set_title(title)
    # Below the axes, so that no legend covers data.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8)
    ax.grid(alpha=0.3)
    return _done(ax.figure, created)


def _draw_arm(ax, segments, color, alpha=1.0, lw=2.5, label=None):
    for j, seg in enumerate(segments):
        ax.plot(
            seg[:, 0],
            seg[:, 1],
            "-",
            color=color,
            lw=lw,
            alpha=alpha,
            solid_capstyle="round",
            label=label if j == 0 else None,
        )
        ax.plot(seg[0, 0], seg[0, 1], "o", color=color, ms=3, alpha=alpha)


def _region_curves(region, n=721):
    phi = np.linspace(-math.pi, math.pi, n)
    m = np.array([mu(region, p) for p in phi])
    return phi, m, region.k * m


def _boundary(region, scale: float = 1.0, n: int = 721) -> np.ndarray:
    """The boundary of scale S1 (scale k: S2) in (theta1, theta2), (n, 2)."""
    phi, m, _ = _region_curves(region, n)
    return np.array(region.theta0) + scale * m[:, None] * np.column_stack(
        [np.cos(phi), np.sin(phi)]
    )


def _polar(scenario: Scenario, thetas):
    """(phi, r) of each theta about the first region's theta0."""
    return np.array([psi0(scenario.regions[0], t) for t in thetas])


def _break_wraps(phi, r):
    """NaN where phi jumps across +-pi, so a plotted path does not streak across."""
    phi, r = np.array(phi, dtype=float), np.array(r, dtype=float)
    jumps = np.nonzero(np.abs(np.diff(phi)) > math.pi)[0] + 1
    return np.insert(phi, jumps, np.nan), np.insert(r, jumps, np.nan)


def _colliding_at(obstacle: JointSpaceObstacle, thetas) -> np.ndarray:
    """Whether each theta collides, read off the measured grid (periodic)."""
    h1 = obstacle.theta1[1] - obstacle.theta1[0]
    h2 = obstacle.theta2[1] - obstacle.theta2[0]
    n1, n2 = obstacle.colliding.shape
    i = np.round((thetas[..., 0] - obstacle.theta1[0]) / h1).astype(int) % n1
    j = np.round((thetas[..., 1] - obstacle.theta2[0]) / h2).astype(int) % n2
    return obstacle.colliding[i, j]


def _joint_space_panel(ax, scenario: Scenario, obstacle: JointSpaceObstacle, reference, others):
    """Figure 4, left: every S1 and S2, the obstacle and the reference in (theta1, theta2)."""
    regions = scenario.regions
    several = len(regions) > 1
    ax.contourf(
        obstacle.theta1,
        obstacle.theta2,
        obstacle.colliding.T.astype(float),
        levels=[0.5, 1.5],
        colors=["0.55"],
    )
    ax.plot([], [], "s", color="0.55", ms=10, label="exact obstacle (geometry query)")
    for i, region in enumerate(regions):
        s1, s2 = _boundary(region), _boundary(region, region.k)
        first = i == 0
        ax.plot(*s1.T, "k-", lw=1.5, label="S1: ellipse (35)" if first else None)
        k_text = "k per region" if several else f"k = {region.k:g}"
        ax.plot(*s2.T, "k--", lw=1, label=f"S2: k mu, {k_text}" if first else None)
        ax.plot(*region.theta0, "k+", ms=10, label="theta0" if first else None)
        if several:
            ax.annotate(
                f"{i}: k = {region.k:.2f}",
                region.theta0,
                fontsize=7,
                xytext=(4, -10),
                textcoords="offset points",
            )
    ax.plot(
        reference[:, 0], reference[:, 1], "-", color="tab:purple", lw=2, label="reference theta_r"
    )
    _draw_fitted(ax, others, lambda boundary: boundary.T)
    ax.set(
        xlabel="theta1 (rad)",
        ylabel="theta2 (rad)",
        title="joint space",
        aspect="equal",
        xlim=(obstacle.theta1[0], obstacle.theta1[-1]),
        ylim=(obstacle.theta2[0], obstacle.theta2[-1]),
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8)


def _draw_fitted(ax, others, coordinates) -> None:
    """The S1 fitted from the geometry beside the scenario's own, each
    boundary drawn in the panel's ``coordinates`` (a function of the N x 2
    boundary in joint space)."""
    for i, other in enumerate(others):
        ax.plot(
            *coordinates(_boundary(other)),
            "-",
            color="tab:green",
            lw=1.2,
            label="S1 fitted from the geometry" if i == 0 else None,
        )


def _phi_r_obstacle(ax, scenario: Scenario, obstacle: JointSpaceObstacle) -> float:
    """The obstacle filled in (phi, r): a polar grid about the first theta0,
    each point looked up in the measured torus grid; returns the largest r."""
    region = scenario.regions[0]
    t0 = np.array(region.theta0)
    r_max = max(3.6, 1.05 * float(_region_curves(region)[2].max()))
    phis = np.linspace(-math.pi, math.pi, 721)
    radii = np.linspace(0.0, r_max, 400)
    P, Rr = np.meshgrid(phis, radii, indexing="ij")
    thetas = np.stack([t0[0] + Rr * np.cos(P), t0[1] + Rr * np.sin(P)], axis=-1)
    ax.contourf(
        P, Rr, _colliding_at(obstacle, thetas).astype(float), levels=[0.5, 1.5], colors=["0.55"]
    )
    ax.plot([], [], "s", color="0.55", ms=10, label="exact obstacle (geometry query)")
    return r_max


def _phi_r_panel(ax, scenario: Scenario, obstacle: JointSpaceObstacle, reference, others):
    """Figure 4, right: the same in (phi, r) about the first region's theta0."""
    several = len(scenario.regions) > 1
    r_max = _phi_r_obstacle(ax, scenario, obstacle)
    _draw_fitted(ax, others, lambda boundary: _break_wraps(*_polar(scenario, boundary).T))
    for i, region in enumerate(scenario.regions):
        first = i == 0
        for scale, style, label in ((1.0, "k-", "mu(phi): S1"), (region.k, "k--", "k mu(phi): S2")):
            ax.plot(
                *_break_wraps(*_polar(scenario, _boundary(region, scale)).T),
                style,
                lw=1.5 if scale == 1.0 else 1,
                label=label if first else None,
            )
    ref = _polar(scenario, reference)
    ax.plot(
        *_break_wraps(ref[:, 0], ref[:, 1]),
        "-",
        color="tab:purple",
        lw=2,
        label="reference in (phi, r): psi0(theta_r)",
    )
    ax.set(
        xlabel="phi (rad)",
        ylabel="r (rad)",
        title="(phi, r) coordinate" + (" about the first theta0" if several else ""),
        xlim=(-math.pi, math.pi),
        ylim=(0, r_max),
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8)


def figure4_joint_space(
    scenario: Scenario, obstacle: JointSpaceObstacle, reference, other_regions=(), *, fig=None
) -> Figure:
    """Every S1 and S2, the exact joint-space obstacle (filled) and the
    reference, in (theta1, theta2) and in (phi, r) about the first region's
    theta0; ``other_regions`` (e.g. the regions fitted from the geometry,
    beside hand-given ones) drawn too.

    Two axes side by side, so it takes ``fig=`` (an empty Figure or
    SubFigure to draw into; a new 12 x 5.2 in Figure when None) and returns
    the Figure.
    """
    fig, (ax1, ax2), created = _grid(fig, (12, 5.2), 1, 2)
    _joint_space_panel(ax1, scenario, obstacle, reference, other_regions)
    _phi_r_panel(ax2, scenario, obstacle, reference, other_regions)
    fig.suptitle("Figure 4: the obstacle region and the reference trajectory")
    return _done(fig, created)


def figure4_workspace(
    scenario: Scenario, swerve: SwerveDiagram, t, reference, reference_clearance, *, ax=None
) -> Figure:
    """The reference (38) followed exactly, posed in the (x, y) work space.

    One axes: draws into ``ax`` (a new 7 x 7.5 in Figure when None) and
    returns its Figure.
    """
    ax, created = _axes(ax, (7, 7.5))
    _draw_obstacle(ax, scenario)
    # Poses evenly spaced in time (the samples crowd where the steps are short).
    picks = np.unique(
        np.minimum(
            np.searchsorted(t, np.linspace(t[0], min(t[-1], scenario.path().end_time), 25)),
            len(t) - 1,
        )
    )
    segments = link_segments(swerve, reference[picks])
    for n, (i, seg) in enumerate(zip(picks, segments, strict=True)):
        hit = reference_clearance[i] < 0
        _draw_arm(
            ax,
            seg,
            "tab:red" if hit else "0.5",
            alpha=0.9 if hit else 0.5,
            lw=2,
            label=("pose in collision" if hit else None)
            if n == int(np.argmin(reference_clearance[picks]))
            else None,
        )
    _draw_arm(ax, segments[0], "0.5", alpha=0.5, lw=2, label="reference pose (38)")
    tip = link_segments(swerve, reference[:: max(1, len(t) // 400)])[:, -1, 1]
    ax.plot(tip[:, 0], tip[:, 1], ":", color="tab:purple", label="tip path")
    title = (
        "Figure 4: the reference followed exactly collides "
        f"(min clearance {reference_clearance.min():.3f} m)"
    )
    return _finish_workspace(ax, created, title, swerve)


def _regions_phi_r(ax, scenario: Scenario):
    """S1 filled and S2's boundary in (phi, r), the other regions seen from the first theta0."""
    phi, m, km = _region_curves(scenario.regions[0])
    ax.fill_between(phi, 0, m, color="0.8", label="S1 (r < mu)")
    ax.plot(phi, km, "k--", lw=1, label="S2 boundary (k mu)")
    for region in scenario.regions[1:]:
        for scale, style in ((1.0, "-"), (region.k, "--")):
            ax.plot(
                *_break_wraps(*_polar(scenario, _boundary(region, scale)).T),
                style,
                color="0.4" if scale == 1.0 else "k",
                lw=1.5 if scale == 1.0 else 1,
            )


def _paths_phi_r(ax, scenario: Scenario, runs, reference, shown):
    """The reference, the avoidance trajectory of ``shown`` and every arm in (phi, r)."""
    ref = _polar(scenario, reference)
    ax.plot(
        *_break_wraps(ref[:, 0], ref[:, 1]), ":", color="tab:purple", lw=1.5, label="reference x_r"
    )
    full = runs.get(shown)
    if full is not None:
        d = _polar(scenario, full.traces["theta_d"])
        ax.plot(
            *_break_wraps(d[:, 0], d[:, 1]),
            "--",
            color=AVOIDANCE_COLOR,
            lw=2,
            label="avoidance trajectory psi^-1(x_r)",
        )
    for variant, run in runs.items():
        p = _polar(scenario, run.traces["theta"])
        ax.plot(
            *_break_wraps(p[:, 0], p[:, 1]),
            color=COLORS[variant],
            ls=LINESTYLES[variant],
            lw=1.5 if variant == shown else 1,
            alpha=1.0 if variant == shown else 0.6,
            label=f"arm, {LABELS[variant]}",
        )


def _time_marks_phi_r(ax, scenario: Scenario, run, color):
    """The run's arm in (phi, r) marked and labelled every 0.5 s."""
    p = _polar(scenario, run.traces["theta"])
    t = run.traces["t"]
    labelled = []
    for ti in np.arange(0.0, t[-1] + 1e-9, 0.5):
        i = min(int(np.searchsorted(t, ti)), len(t) - 1)
        if any(np.hypot(*(p[i] - q)) < 0.12 for q in labelled):
            continue  # the arm has (nearly) stopped: one label is enough
        labelled.append(p[i])
        ax.plot(*p[i], "o", color=color, ms=4)
        ax.annotate(f"{t[i]:.1f} s", p[i], fontsize=7, xytext=(3, 3), textcoords="offset points")


def figure7_phi_r(scenario: Scenario, runs, reference, *, ax=None) -> Figure:
    """The arm's path in (phi, r) against the avoidance trajectory.

    One axes: draws into ``ax`` (a new 9 x 5.5 in Figure when None) and
    returns its Figure.
    """
    ax, created = _axes(ax, (9, 5.5))
    shown = featured(runs)
    _regions_phi_r(ax, scenario)
    _paths_phi_r(ax, scenario, runs, reference, shown)
    if shown in runs:
        _time_marks_phi_r(ax, scenario, runs[shown], COLORS[shown])
    ax.set(
        xlabel="phi (rad)",
        ylabel="r (rad)",
        xlim=(-0.2, math.pi),
        ylim=(0, 3.6),
        title="Figure 7: the arm in the (phi, r) coordinate (moving right to left)",
    )
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return _done(ax.figure, created)


def _tip_paths(ax, swerve: SwerveDiagram, runs, shown, every):
    """The tip's path of the avoidance trajectory of ``shown`` and of every arm."""
    tip_d = link_segments(swerve, runs[shown].traces["theta_d"][::every])[:, -1, 1]
    ax.plot(
        tip_d[:, 0],
        tip_d[:, 1],
        "--",
        color=AVOIDANCE_COLOR,
        lw=2,
        label="tip, avoidance trajectory",
    )
    for variant, run in runs.items():
        tip = link_segments(swerve, run.traces["theta"][::every])[:, -1, 1]
        ax.plot(
            tip[:, 0],
            tip[:, 1],
            color=COLORS[variant],
            ls=LINESTYLES[variant],
            lw=1.2 if variant == shown else 0.8,
            alpha=1.0 if variant == shown else 0.6,
            label=f"tip, {LABELS[variant]}",
        )


def figure8_workspace(scenario: Scenario, swerve: SwerveDiagram, runs, *, ax=None) -> Figure:
    """The arm in the (x, y) work space: snapshots of the featured variant's
    motion (full, or governed where full does not run), its tip path against
    the avoidance trajectory's.

    One axes (and a colour bar beside it): draws into ``ax`` (a new
    7.5 x 7.5 in Figure when None) and returns its Figure.
    """
    shown = featured(runs)
    full = runs[shown]
    t = full.traces["t"]
    ax, created = _axes(ax, (7.5, 7.5))
    _draw_obstacle(ax, scenario)
    _tip_paths(ax, swerve, runs, shown, max(1, len(t) // 600))
    end = min(t[-1], scenario.path().end_time + 0.5)
    picks = [int(np.searchsorted(t, ti)) for ti in np.linspace(0.0, end, 19)]
    segments = link_segments(swerve, full.traces["theta"][picks])
    cmap = matplotlib.colormaps["viridis"]
    shade = lambda n: cmap(0.85 * n / max(1, len(segments) - 1))  # noqa: E731 (no pale yellow)
    for n, seg in enumerate(segments):
        _draw_arm(ax, seg, shade(n), alpha=0.8, lw=2)
    cmap = ListedColormap([shade(n) for n in range(len(segments))])
    sm = ScalarMappable(cmap=cmap, norm=Normalize(t[picks[0]], t[picks[-1]]))
    ax.figure.colorbar(sm, ax=ax, label=f"snapshot time (s), {shown} variant", shrink=0.8)
    clearance = full.summary.min_clearance_m
    title = f"Figure 8: the arm in the work space (min clearance {clearance:.4f} m)"
    return _finish_workspace(ax, created, title, swerve)
