"""The figures of an arm of n joints (swerve.analysis.arm_figures, and the
per-joint figures of swerve.analysis.plots on three joints): returned as a
Figure or drawn into the caller's axes, one panel per joint, and the joint
space's planes through theta0 with orthonormal axes."""

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from swerve.analysis import arm_figures, plots
from swerve.systems.ellipsoid import EllipsoidRegion, semi_axes

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module")
def arm():
    """Two short runs of the 3-link planar arm (its fit is cached on disk
    after the first load) and what the figures need beside them."""
    from swerve.diagrams.run import simulate
    from swerve.diagrams.scenario_file import load_scenario
    from swerve.diagrams.swerve_diagram import make_swerve_diagram

    scenario = load_scenario(SCENARIOS / "three_link.toml").replace(duration=2.0)
    runs = {v: simulate(scenario, variant=v) for v in ("none", "governed")}
    t = runs["none"].traces["t"]
    return {
        "scenario": scenario,
        "runs": runs,
        "swerve": make_swerve_diagram(scenario, variant="governed", log_period=None),
        "t": t,
        "reference": np.array([scenario.path().value(x) for x in t]),
    }


def _plane(arm):
    return arm_figures.principal_plane_figure(arm["scenario"], arm["runs"], arm["reference"])


def test_the_new_figures_are_returned_and_saved(arm, tmp_path):
    for name, fig in (
        ("plane", _plane(arm)),
        ("workspace", arm_figures.workspace_3d_figure(arm["scenario"], arm["swerve"], arm["runs"])),
    ):
        assert isinstance(fig, Figure)
        assert fig.axes and fig.axes[0].has_data()
        path = plots.save_figure(fig, tmp_path / f"{name}.png")
        assert path.stat().st_size > 10000, name


def test_the_new_figures_draw_into_the_callers_axes(arm):
    mine = Figure()
    left, right = mine.subplots(1, 2)
    done = arm_figures.principal_plane_figure(
        arm["scenario"], arm["runs"], arm["reference"], ax=right
    )
    assert done is mine and right.lines and not left.has_data()
    mine = Figure()
    flat = mine.add_subplot(1, 2, 1)
    space = mine.add_subplot(1, 2, 2, projection="3d")
    assert (
        arm_figures.workspace_3d_figure(arm["scenario"], arm["swerve"], arm["runs"], ax=space)
        is mine
    )
    assert space.lines and not flat.has_data()
    with pytest.raises(ValueError, match="3-D axes"):
        arm_figures.workspace_3d_figure(arm["scenario"], arm["swerve"], arm["runs"], ax=flat)


@pytest.mark.parametrize(
    "name, args",
    [
        ("figure5_joint_rates", lambda d: (d["runs"], d["scenario"].control.vmax)),
        ("figure6_joint_angles", lambda d: (d["runs"], d["t"], d["reference"])),
        ("torques_figure", lambda d: (d["runs"],)),
    ],
)
def test_one_panel_per_joint(name, args, arm):
    fig = getattr(plots, name)(*args(arm))
    assert len(fig.axes) == 3 and all(ax.lines for ax in fig.axes)
    assert fig.get_figheight() > 8  # taller than the two-joint figure
    mine = Figure()
    left, right = mine.subfigures(1, 2)
    assert getattr(plots, name)(*args(arm), fig=right) is mine
    assert len(right.axes) == 3 and not left.axes


def test_time_scales_and_clearance_on_three_joints(arm):
    fig = plots.time_scales_figure(arm["runs"])
    labels = [line.get_label() for line in fig.axes[1].lines]
    assert any(label.startswith("s1 = s2 = s3, governed") for label in labels)
    assert plots.clearance_figure(arm["runs"]).axes[0].has_data()


def _orthonormal_through(plane, region):
    assert np.allclose(plane.axes @ plane.axes.T, np.eye(2), atol=1e-12)
    assert np.allclose(plane.theta0, region.theta0)
    assert np.allclose(arm_figures.project(plane, region.theta0), 0.0)


def test_the_principal_plane_holds_theta0_and_s1s_largest_axes(arm):
    region = arm["scenario"].regions[0]
    plane = arm_figures.principal_plane(region)
    _orthonormal_through(plane, region)
    semi, axes = semi_axes(region)
    for i in range(2):  # the plane's axes are S1's two largest, up to sign
        assert abs(plane.axes[i] @ axes[i]) == pytest.approx(1.0)
        assert np.linalg.norm(region.matrix @ plane.axes[i]) == pytest.approx(1 / semi[i])
    # The drawn section is where rho = 1 (and k for S2) in the plane.
    for scale in (1.0, region.k):
        curve = arm_figures.section(region, plane, scale)
        thetas = plane.theta0 + curve @ plane.axes
        assert np.allclose([region.rho(t) for t in thetas], scale)
        assert np.allclose(np.abs(curve).max(axis=0), scale * semi[:2], rtol=1e-3)


def test_the_reference_plane_holds_the_reference_and_its_deformation(arm):
    region = arm["scenario"].regions[0]
    plane = arm_figures.reference_plane(region, arm["reference"])
    _orthonormal_through(plane, region)
    for thetas in (arm["reference"], arm["runs"]["governed"].traces["theta_d"]):
        back = plane.theta0 + arm_figures.project(plane, thetas) @ plane.axes
        assert np.abs(back - thetas).max() < 1e-6


def test_a_slab_has_a_plane_and_no_ellipse():
    region = EllipsoidRegion(theta0=(0.1, 0.2, 0.3), L=((2.0, 0.0, 0.0),))
    plane = arm_figures.principal_plane(region)
    _orthonormal_through(plane, region)
    assert arm_figures.section(region, plane) is None  # a strip: two lines, no ellipse
    edges = arm_figures.strip_lines(region, plane)
    for point, direction in edges:  # |theta1 - 0.1| = 1/2 along either edge
        for x in (point, point + 3.0 * direction):
            assert region.rho(plane.theta0 + x @ plane.axes) == pytest.approx(1.0)
    assert len(edges) == 2
    with pytest.raises(ValueError, match="two joints"):
        arm_figures.principal_plane(EllipsoidRegion(theta0=(0.0,), L=((1.0,),)))


def test_axis_labels_name_the_joints_and_drop_small_weights():
    assert arm_figures.axis_label(0, [0.71, 0.70, 0.01]) == "axis 1 = 0.71 theta1 + 0.70 theta2"
    assert arm_figures.axis_label(1, [0.03, -0.6, 0.8]) == "axis 2 = -0.60 theta2 + 0.80 theta3"


def test_the_report_has_a_caption_for_every_arm_figure_and_traces_per_joint(arm, tmp_path):
    from swerve.analysis import report, run_files

    saved = {}

    def save(key, fig):
        assert isinstance(fig, Figure), key
        saved[key] = f"{key}.png"

    report._figures(save, arm["scenario"], arm["swerve"], arm["runs"], None, arm["reference"])
    files = {**saved, "diagram_svg": "diagram.svg", "diagram_png": "diagram.png"}
    captioned = [key for key, _ in report._captions(files, "governed", polar=False)]
    assert set(captioned) == set(files) - {"diagram_svg"}
    assert not {"fig4_joint_space", "fig7_phi_r", "fig8_workspace"} & set(saved)
    columns = run_files.arm_trace_columns(3)
    path = run_files.write_traces_csv(tmp_path / "t.csv", arm["runs"]["governed"], columns)
    header = path.read_text().splitlines()[0].split(",")
    assert "theta3 [rad]" in header and "s3 [1]" in header and "theta_d3 [rad]" in header
    assert len(header) == len(set(header))
