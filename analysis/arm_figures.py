"""The figures of an arm of n joints, where the paper's (theta1, theta2) and
(x, y) figures (4, 7, 8) do not apply: the joint space seen in the plane of
S1's two largest principal axes, and the work space in 3-D.

As in swerve.analysis.plots: every function draws into the caller's axes
(``ax=``; a 3-D one for workspace_3d_figure) or, given none, into a new
``matplotlib.figure.Figure`` made without pyplot, and returns the Figure
drawn into; nothing here sets a backend or imports pyplot.
"""

from __future__ import annotations

import math
import typing

import matplotlib
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure

from swerve.analysis.plots import (
    AVOIDANCE_COLOR,
    COLORS,
    LABELS,
    LINESTYLES,
    _axes,
    _done,
    featured,
    link_segments_3d,
)
from swerve.diagrams.scenario import Obstacle, Scenario
from swerve.diagrams.swerve_diagram import SwerveDiagram
from swerve.systems.ellipsoid import semi_axes

SMALL_WEIGHT = 0.05
"""A joint's weight in an axis label below this is left out of the label."""

OBSTACLE_COLOR = "0.3"

OBSTACLE_LENGTH = 1.0
"""A cylinder's length and a two-sided box's height when not given, m (the
obstacle model's)."""


# --- The joint space in a plane through theta0 -------------------------------


class Plane(typing.NamedTuple):
    """A plane of joint space: through ``theta0``, spanned by the rows of
    ``axes`` (2 x n, orthonormal); ``title`` says which plane it is."""

    theta0: np.ndarray
    axes: np.ndarray
    title: str


def _oriented(axes) -> np.ndarray:
    """The axes (rows), each turned so that its largest weight is positive."""
    axes = np.array(axes, dtype=float)
    return axes * np.sign(axes[np.arange(len(axes)), np.argmax(np.abs(axes), axis=1)])[:, None]


def has_plane(scenario: Scenario) -> bool:
    """Whether the scenario's joint space has a plane to cut (two joints or
    more; principal_plane)."""
    return len(scenario.regions[0].theta0) >= PLANE_JOINTS


PLANE_JOINTS = 2
"""The joints a joint-space plane needs."""


def principal_plane(region) -> Plane:
    """The plane through the region's theta0 spanned by S1's two largest
    principal axes (semi_axes). A region of rank 1 (a slab) has one: the
    second axis is then one along which rho does not change.

    Raises:
        ValueError: an arm of one joint (no plane).
    """
    theta0 = np.asarray(region.theta0, dtype=float)
    if len(theta0) < PLANE_JOINTS:
        raise ValueError("a joint-space plane needs two joints or more")
    semi, axes = semi_axes(region)
    if len(semi) < 2:
        free = np.linalg.svd(region.matrix, full_matrices=True)[2][-1]
        axes = np.vstack([axes[0], free])
    shown = ", ".join(f"s{i + 1} = {s:.2f}" for i, s in enumerate(semi[:2]))
    # The third semi-axis, across the plane (more would not fit in the title).
    across = f" (s3 = {semi[2]:.2f} rad across it)" if len(semi) == 3 else ""
    return Plane(
        theta0, _oriented(axes[:2]), f"the plane of S1's largest axes, {shown} rad{across}"
    )


def reference_plane(region, reference) -> Plane:
    """The plane through the region's theta0 that holds the reference
    ``reference`` (poses, rows) best in the least-squares sense: exactly when
    the reference moves along one straight segment, and then the deformed
    reference theta_d = D(theta_r) lies in it too (D moves each pose along
    L's row space, all of it for a region of full rank: radially from theta0).
    The principal plane when the reference spans no plane (it stands still).
    """
    theta0 = np.asarray(region.theta0, dtype=float)
    w = np.atleast_2d(np.asarray(reference, dtype=float)) - theta0
    _, sv, vt = np.linalg.svd(w, full_matrices=False)
    if len(sv) < 2 or sv[1] <= 1e-9 * max(sv[0], 1e-300):
        return principal_plane(region)
    return Plane(theta0, _oriented(vt[:2]), "the plane through theta0 that holds the reference")


def project(plane: Plane, thetas) -> np.ndarray:
    """Each theta's coordinates in the plane, rad, shape (len(thetas), 2)."""
    return (np.atleast_2d(np.asarray(thetas, dtype=float)) - plane.theta0) @ plane.axes.T


def axis_label(i: int, weights) -> str:
    """ "axis 1 = 0.71 theta1 + 0.70 theta2": the plane's axis as a
    combination of the joints, weights under SMALL_WEIGHT left out."""
    text = ""
    for j, w in enumerate(weights):
        if abs(w) >= SMALL_WEIGHT:
            sign = ("-" if w < 0 else "") if not text else (" - " if w < 0 else " + ")
            text += f"{sign}{abs(w):.2f} theta{j + 1}"
    return f"axis {i + 1} = {text}"


def _in_plane(region, plane: Plane):
    """(A, offset): rho = |A (p + offset)| at the plane's point p (its coordinates)."""
    offset = (plane.theta0 - np.asarray(region.theta0)) @ plane.axes.T
    if np.linalg.norm(plane.theta0 - np.asarray(region.theta0) - offset @ plane.axes) > 1e-9:
        raise ValueError("the plane does not pass through the region's theta0")
    return region.matrix @ plane.axes.T, offset


def section(region, plane: Plane, scale: float = 1.0, n: int = 361) -> np.ndarray | None:
    """The boundary of scale S1 (scale k: S2) where the plane cuts it, in the
    plane's coordinates, an (n, 2) closed curve: an ellipse, the points
    (a, b) of rho = |L (a u + b v)| = scale; None where the plane cuts an
    unbounded strip (L does not bound one of its directions: strip_lines)."""
    A, offset = _in_plane(region, plane)
    lam, Q = np.linalg.eigh(A.T @ A)
    if lam[0] <= 1e-12 * lam[1]:
        return None
    angles = np.linspace(0.0, 2 * math.pi, n)
    circle = np.column_stack([np.cos(angles), np.sin(angles)])
    return (circle * (scale / np.sqrt(lam))) @ Q.T - offset


def strip_lines(region, plane: Plane, scale: float = 1.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Where the plane cuts scale S1 in a strip (a slab, or a plane along a
    direction L does not bound): its two edges, each (a point, a direction),
    in the plane's coordinates; [] for an ellipse (section) or a plane that
    L does not see."""
    A, offset = _in_plane(region, plane)
    lam, Q = np.linalg.eigh(A.T @ A)
    if lam[1] <= 0.0 or lam[0] > 1e-12 * lam[1]:
        return []
    d = scale / math.sqrt(lam[1])
    return [(side * d * Q[:, 1] - offset, Q[:, 0]) for side in (-1.0, 1.0)]


def _plane_regions(ax, scenario: Scenario, plane: Plane):
    """S1 (filled) and S2 of the first region where the plane cuts them, the
    other regions' theta0 projected."""
    region = scenario.regions[0]
    s1, s2 = section(region, plane), section(region, plane, region.k)
    labels = ("S1 (rho = 1)", f"S2 (rho < k = {region.k:.2f})")
    if s1 is not None:
        ax.fill(*s1.T, color="0.85", zorder=0)
        ax.plot(*s1.T, "k-", lw=1.5, label=labels[0])
        ax.plot(*s2.T, "k--", lw=1, label=labels[1])
    for scale, style, label in ((1.0, "-", labels[0]), (region.k, "--", labels[1])):
        for i, (point, direction) in enumerate(strip_lines(region, plane, scale)):
            ax.axline(
                point, point + direction, color="k", ls=style, label=label if i == 0 else None
            )
    ax.plot(0.0, 0.0, "k+", ms=10, label="theta0")
    for i, other in enumerate(scenario.regions[1:], 1):
        p = project(plane, other.theta0)[0]
        ax.plot(*p, "kx", ms=8, label="theta0 of another region" if i == 1 else None)
        ax.annotate(f"region {i}", p, fontsize=7, xytext=(4, 4), textcoords="offset points")


def _plane_paths(ax, plane: Plane, runs, reference, shown):
    """The reference, the deformed reference of ``shown`` and every arm, projected."""
    ref = project(plane, reference)
    ax.plot(*ref.T, ":", color="tab:purple", lw=1.8, label="reference theta_r")
    if shown in runs and "theta_d" in runs[shown].traces:
        d = project(plane, runs[shown].traces["theta_d"])
        ax.plot(
            *d.T, "--", color=AVOIDANCE_COLOR, lw=2, label=f"deformed reference theta_d, {shown}"
        )
    _plot_runs(ax, runs, shown, lambda run: project(plane, run.traces["theta"]), "arm", 1.5, 1)
    ax.plot(*ref[0], "o", color="tab:purple", ms=5, label="start")
    ax.plot(*ref[-1], "s", color="tab:purple", ms=5, label="goal")


def principal_plane_figure(
    scenario: Scenario, runs, reference, *, ax=None, plane: Plane | None = None
) -> Figure:
    """The joint space of an arm of n joints seen in a plane through the
    first region's theta0: by default the plane spanned by S1's two largest
    principal axes (principal_plane; reference_plane gives the plane that
    holds the reference); the axes' labels say which joints they combine.

    S1 and S2 are drawn as their sections by the plane (section). In the
    principal plane these are also their shadows, the ellipses of semi-axes
    (s1, s2) and k (s1, s2): every pose of S1 projects inside the S1 ellipse,
    so a projected path that stays outside it stays outside S1 (one inside it
    may pass S1 across the plane). Drawn projected onto the plane: the
    reference theta_r, the featured run's deformed reference theta_d and
    each run's arm path; the other regions' theta0 are marked.

    One axes: draws into ``ax`` (a new 11 x 7 in Figure when None) and
    returns its Figure.
    """
    ax, created = _axes(ax, (11, 7))
    shown = featured(runs)
    plane = principal_plane(scenario.regions[0]) if plane is None else plane
    _plane_regions(ax, scenario, plane)
    _plane_paths(ax, plane, runs, reference, shown)
    ax.set(
        xlabel=axis_label(0, plane.axes[0]) + " (rad)",
        ylabel=axis_label(1, plane.axes[1]) + " (rad)",
        aspect="equal",
    )
    ax.set_title(f"Joint space in {plane.title}", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    ax.grid(alpha=0.3)
    return _done(ax.figure, created)


# --- The work space in 3-D ---------------------------------------------------


def tip_points(swerve: SwerveDiagram, thetas) -> np.ndarray:
    """The tip frame's (swerve.urdf.TIP_FRAME) origin in the world at each
    pose, shape (len(thetas), 3)."""
    from swerve.urdf import TIP_FRAME

    plant = swerve.plant
    frame = plant.GetFrameByName(TIP_FRAME, swerve.arm)
    context = plant.CreateDefaultContext()
    out = np.empty((len(thetas), 3))
    for i, theta in enumerate(thetas):
        plant.SetPositions(context, swerve.arm, theta)
        out[i] = frame.CalcPoseInWorld(context).translation()
    return out


def _obstacle_surface(obstacle: Obstacle) -> list[np.ndarray]:
    """The obstacle's wireframe in the world: curves, each (points, 3)."""
    from pydrake.math import RigidTransform, RotationMatrix

    from swerve.diagrams.scene import obstacle_pose

    X_WB = obstacle_pose(obstacle)
    a = np.linspace(0.0, 2 * math.pi, 49)
    if obstacle.shape == "sphere":
        r = obstacle.radius
        rings = [
            np.column_stack(
                [
                    r * np.cos(a) * math.sin(v),
                    r * np.sin(a) * math.sin(v),
                    np.full_like(a, r * math.cos(v)),
                ]
            )
            for v in np.linspace(0.0, math.pi, 9)[1:-1]
        ]
        b = np.linspace(0.0, math.pi, 25)
        rings += [
            np.column_stack(
                [r * np.sin(b) * math.cos(u), r * np.sin(b) * math.sin(u), r * np.cos(b)]
            )
            for u in np.linspace(0.0, math.pi, 6, endpoint=False)
        ]
        curves = rings
    elif obstacle.shape == "box":
        sx, sy, *sz = obstacle.size
        half = 0.5 * np.array([sx, sy, sz[0] if sz else OBSTACLE_LENGTH])
        X_WB = X_WB @ RigidTransform(RotationMatrix.MakeZRotation(obstacle.yaw))
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * half
        curves = [
            corners[[p, q]]
            for p in range(8)
            for q in range(p + 1, 8)
            if np.count_nonzero(corners[p] != corners[q]) == 1
        ]
    else:
        r = obstacle.radius
        half = 0.5 * (obstacle.length if obstacle.length is not None else OBSTACLE_LENGTH)
        curves = [
            np.column_stack([r * np.cos(a), r * np.sin(a), np.full_like(a, z)])
            for z in np.linspace(-half, half, 5)
        ]
        curves += [
            np.array([[r * math.cos(u), r * math.sin(u), z] for z in (-half, half)])
            for u in np.linspace(0.0, 2 * math.pi, 12, endpoint=False)
        ]
    return [(X_WB @ c.T).T for c in curves]


def _draw_obstacles_3d(ax, scenario: Scenario) -> list[np.ndarray]:
    """Every obstacle as a wireframe; returns the points drawn."""
    drawn = []
    several = len(scenario.obstacles) > 1
    for i, obstacle in enumerate(scenario.obstacles):
        for n, curve in enumerate(_obstacle_surface(obstacle)):
            first = i == 0 and n == 0
            label = f"obstacles ({obstacle.shape}...)" if several else obstacle.shape
            ax.plot(
                *curve.T,
                "-",
                color=OBSTACLE_COLOR,
                lw=0.7,
                label=f"obstacle: {label}" if first else None,
            )
            drawn.append(curve)
        if several:
            ax.text(*obstacle.position, f" {i}", fontsize=8)
    return drawn


def _tip_paths_3d(ax, swerve: SwerveDiagram, runs, shown, every) -> list[np.ndarray]:
    """The tip's path of the deformed reference of ``shown`` and of every arm."""
    drawn = []
    if "theta_d" in runs[shown].traces:
        tip = tip_points(swerve, runs[shown].traces["theta_d"][::every])
        ax.plot(*tip.T, "--", color=AVOIDANCE_COLOR, lw=2, label=f"tip, theta_d of {shown}")
        drawn.append(tip)
    drawn += _plot_runs(
        ax, runs, shown, lambda run: tip_points(swerve, run.traces["theta"][::every]), "tip",
        1.4, 0.9,
    )  # fmt: skip
    return drawn


def _plot_runs(ax, runs, shown, points_of, what: str, lw_shown: float, lw: float) -> list:
    """Each run's path (``points_of(run)``, N x 2 or N x 3), the featured one
    ``shown`` drawn bolder; returns the paths."""
    paths = []
    for variant, run in runs.items():
        path = points_of(run)
        ax.plot(
            *path.T,
            color=COLORS[variant],
            ls=LINESTYLES[variant],
            lw=lw_shown if variant == shown else lw,
            alpha=1.0 if variant == shown else 0.7,
            label=f"{what}, {LABELS[variant]}",
        )
        paths.append(path)
    return paths


def _snapshots_3d(ax, swerve: SwerveDiagram, run, shown, end, count=13) -> np.ndarray:
    """The arm's capsule centre lines at ``count`` times up to ``end``,
    coloured by time (a colour bar beside); returns the points drawn."""
    t = run.traces["t"]
    picks = [min(int(np.searchsorted(t, ti)), len(t) - 1) for ti in np.linspace(0, end, count)]
    segments = link_segments_3d(swerve, run.traces["theta"][picks])
    cmap = matplotlib.colormaps["viridis"]
    shades = [cmap(0.85 * n / max(1, len(segments) - 1)) for n in range(len(segments))]
    for n, pose in enumerate(segments):
        for j, seg in enumerate(pose):
            label = f"arm ({shown}), capsule centre lines" if n == 0 and j == 0 else None
            ax.plot(*seg.T, "-", color=shades[n], lw=2.5, alpha=0.85, label=label)
            ax.plot(*seg[0], "o", color=shades[n], ms=3)
    sm = ScalarMappable(cmap=ListedColormap(shades), norm=Normalize(t[picks[0]], t[picks[-1]]))
    ax.figure.colorbar(sm, ax=ax, label=f"snapshot time (s), {shown}", shrink=0.6, pad=0.08)
    start = segments[:, 0, 0]  # the first link's inner end
    if np.ptp(start, axis=0).max() < 1e-9 and np.linalg.norm(start[0]) > 1e-9:
        # It never moves (a fixed column or shoulder, no capsule): joined to the base.
        ax.plot(*np.array([np.zeros(3), start[0]]).T, "-", color="0.5", lw=3, label="base")
    return segments.reshape(-1, 3)


def _equal_aspect(ax, points: np.ndarray, margin: float = 0.03) -> None:
    """Limits around ``points`` and one scale on the three axes."""
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_box_aspect(hi - lo)


def workspace_3d_figure(scenario: Scenario, swerve: SwerveDiagram, runs, *, ax=None) -> Figure:
    """The arm in the 3-D work space: snapshots of the featured run (its
    links' capsule centre lines, posed with the plant, coloured by time), the
    tip path (swerve.urdf.TIP_FRAME) of every run and of the featured run's
    deformed reference, each obstacle as a wireframe, one scale on all axes.

    One 3-D axes (and a colour bar beside it): draws into ``ax`` (axes made
    with ``projection="3d"``; a new 9 x 8.5 in Figure when None) and returns
    its Figure.
    """
    if ax is None:
        ax, created = Figure(figsize=(9, 8.5)).add_subplot(projection="3d"), True
    else:
        created = False
        if getattr(ax, "name", None) != "3d":
            raise ValueError('workspace_3d_figure draws into 3-D axes (projection="3d")')
    shown = featured(runs)
    run = runs[shown]
    t = run.traces["t"]
    drawn = [np.zeros((1, 3))]  # the base
    drawn += _draw_obstacles_3d(ax, scenario)
    drawn += _tip_paths_3d(ax, swerve, runs, shown, max(1, len(t) // 600))
    end = min(t[-1], scenario.path().end_time + 0.5)
    drawn.append(_snapshots_3d(ax, swerve, run, shown, end))
    if created:  # a planar arm seen more from above, a spatial one more from the side
        ax.view_init(elev=50 if np.ptp(drawn[-1][:, 2]) < 1e-9 else 25, azim=-65)
    ax.plot(0.0, 0.0, 0.0, "k^", ms=7, label="world origin")
    _equal_aspect(ax, np.vstack(drawn))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.set_title(
        f"The arm in the work space (min clearance {run.summary.min_clearance_m:.4f} m, {shown})"
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=2, fontsize=8)
    return _done(ax.figure, created)
