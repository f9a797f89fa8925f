"""Regions in the reference's plane (docs/n_joints.md, "Obstacles in the middle
of the reach"): the math of a plane region, the plane fit on the spatial arm
and the Panda, the checks every run of a plane region passes, and closed-loop
runs."""

import importlib.util
import io
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from swerve.diagrams import plane_checks, plane_fit
from swerve.diagrams.fitting import check_regions
from swerve.diagrams.run import simulate
from swerve.diagrams.scenario import Obstacle
from swerve.diagrams.scenario_file import load_scenario
from swerve.systems import fit, plane
from swerve.systems.checks import ScenarioError
from swerve.systems.ellipsoid import EllipsoidRegion, squeeze, unsqueeze

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = pytest.mark.skipif(
    importlib.util.find_spec("cmeel") is None, reason="the robots extra is not installed"
)

MID_LINK = """
duration = 6.0
[arm]
urdf = "package://swerve/spatial_arm.urdf"
[obstacle]                     # at the middle of the forearm, at the reference's mid-pose
shape = "sphere"
center = [0.477, 0.0, 0.152]
radius = 0.06
[region]
fit = "plane"
[control]
variant = "governed"
vmax = 2.0
[reference]
times = [0.0, 1.0, 4.0]
waypoints = [[-0.8, 0.3, 0.0], [-0.8, 0.3, 0.0], [0.8, 0.3, 0.0]]
"""


@pytest.fixture(scope="module")
def mid_link(tmp_path_factory):
    path = tmp_path_factory.mktemp("plane") / "mid_link.toml"
    path.write_text(MID_LINK)
    return load_scenario(path)


# --- the math ---------------------------------------------------------------


def _random_plane_region(n=7, seed=0):
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    e /= np.linalg.norm(e)
    (_, u), *_ = plane.candidate_directions(e, rng.normal(size=n), random=0)
    grid = plane.PlaneGrid(rng.normal(size=n), e, u, 0.05, 101)
    ellipse = fit.Ellipse((0.2, -0.1), 0.6, 0.3, 0.4)
    return plane.plane_region(grid, ellipse, 1.7), grid


def test_d_of_a_plane_region_maps_points_of_the_plane_into_the_plane():
    region, grid = _random_plane_region()
    basis = np.vstack([grid.e, grid.u]).T
    rng = np.random.default_rng(1)
    for p, q in rng.uniform(-1.0, 1.0, size=(200, 2)):
        theta = grid.origin + p * grid.e + q * grid.u
        if not 1.0 < region.rho(theta) < region.k:
            continue
        for y in (squeeze(region, theta), unsqueeze(region, theta)):
            off = (y - grid.origin) - basis @ (basis.T @ (y - grid.origin))
            assert np.linalg.norm(off) < 1e-12


def test_a_plane_region_is_rank_two_in_more_than_two_joints():
    region, _ = _random_plane_region()
    assert plane.is_plane_region(region) and region.rank == 2
    assert not plane.is_plane_region(EllipsoidRegion(theta0=(0, 0, 0), L=np.eye(3)))
    assert plane.guarantee([region]) == "references in the plane"


def test_the_candidates_are_orthogonal_to_the_stretch_and_distinct():
    e = np.array([1.0, 0.0, 0.0])
    named = plane.candidate_directions(e, np.array([1.0, 1.0, 0.0]), random=4, seed=3)
    names = [name for name, _ in named]
    assert names[:3] == ["the clearance's gradient", "joint 3's axis", "random direction 1"]
    for _, u in named:
        assert abs(u @ e) < 1e-12 and abs(np.linalg.norm(u) - 1) < 1e-12


def test_k_in_plane_keeps_forbidden_cells_and_named_points_outside_s2():
    region, grid = _random_plane_region()
    cell = np.array([[grid.half + 20, grid.half]])
    k, why = plane.k_in_plane(region, grid, {"a colliding cell": cell}, {}, 2.0)
    corners = plane.corners(grid, cell)
    theta = grid.origin + np.outer(corners[:, 0], grid.e) + np.outer(corners[:, 1], grid.u)
    assert plane.rho_of_points(region, theta).min() >= k - 1e-12
    assert why in ("a colliding cell", "k <= 2")


# --- the fit and the checks on a sphere at the middle of a link -------------


def test_the_plane_fit_certifies_a_sphere_at_the_middle_of_a_link(mid_link):
    (f,) = plane_fit.fit_plane_regions(mid_link)
    assert plane.is_plane_region(f.region)
    assert f.clearance >= plane_checks.PLANE_MARGIN and f.region.k > 1.2
    assert abs(np.asarray(f.e) @ np.asarray(f.u)) < 1e-12
    check_regions(mid_link.replace(regions=[f.region]))  # the run's checks pass


def test_a_region_with_a_colliding_cell_in_s2_outside_s1_is_refused(mid_link):
    """A second sphere in the region's plane, inside S2 and off the deformed
    reference: the plane's cells find it."""
    (f,) = plane_fit.fit_plane_regions(mid_link)
    region = f.region
    # A pose of the plane between S1 and S2, on the far side from the deformed path.
    basis = plane.plane_basis(region)
    semi = 1.0 / np.linalg.svd(region.matrix, compute_uv=False)
    side = basis[:, 1] if basis[1, 1] > 0 else -basis[:, 1]
    pose = np.asarray(region.theta0) + 0.5 * (1 + region.k) * semi.min() * side
    sphere = _sphere_at_tip(mid_link, pose)
    crafted = mid_link.replace(obstacles=[*mid_link.obstacles, sphere], regions=[region])
    with pytest.raises(ScenarioError) as refused:
        plane_checks.check_plane_regions(crafted)
    assert "inside S2 but outside S1" in str(refused.value)


def test_a_deformed_reference_that_clips_the_obstacle_is_refused(mid_link):
    """The fitted region kept for a sphere grown by 5 cm: the deformed
    reference now passes within the margin of it."""
    (f,) = plane_fit.fit_plane_regions(mid_link)
    (sphere,) = mid_link.obstacles
    bigger = Obstacle(shape="sphere", center=sphere.center, radius=sphere.radius + 0.05)
    with pytest.raises(ScenarioError) as refused:
        plane_checks.check_plane_regions(mid_link.replace(obstacles=[bigger], regions=[f.region]))
    message = str(refused.value)
    assert message.startswith("region = 'clearance") and "deformed reference" in message


def test_governed_goes_around_a_sphere_at_the_middle_of_a_link(mid_link):
    result = simulate(mid_link)
    s = result.summary
    assert s.reference_min_clearance_m < -0.05  # the reference cuts deep into the sphere
    assert not s.collided and s.min_clearance_m > 0.02
    assert max(s.max_joint_rate) <= mid_link.control.vmax
    assert s.settle_time_s is not None and s.final_error_rad < 1e-3
    assert s.region_guarantee == "references in the plane"
    # The run's record keeps what its checks measured: the certified clearance.
    checks = result.checks
    assert checks.guarantee == s.region_guarantee and checks.coverage is None
    assert checks.plane_clearance_m >= plane_checks.PLANE_MARGIN


def _sphere_at_tip(scenario, pose):
    from swerve.diagrams.planning import planning
    from swerve.urdf import TIP_FRAME

    model = planning(scenario)
    context = model.plant.CreateDefaultContext()
    model.plant.SetPositions(context, pose)
    p = model.plant.GetFrameByName(TIP_FRAME, model.arm).CalcPoseInWorld(context).translation()
    return Obstacle(shape="sphere", center=tuple(p), radius=0.03)


# --- the Panda --------------------------------------------------------------


@pytest.fixture(scope="module")
def panda():
    return load_scenario(ROOT / "scenarios" / "panda.toml")


@ROBOTS
def test_the_panda_tracks_its_reference_to_the_goal(panda):
    """With the exact model and no time scaling, tracking reaches the goal
    within 1e-3 rad one second after the reference ends."""
    end = panda.reference.times[-1]
    s = simulate(panda.replace(duration=end + 1.0), variant="tracking").summary
    assert s.final_error_rad < 1e-3


@ROBOTS
def test_governed_on_the_panda_avoids_the_sphere_within_vmax_and_settles(panda):
    s = simulate(panda).summary
    assert s.reference_min_clearance_m < 0.0
    assert not s.collided and s.min_clearance_m > 0.01
    assert max(s.max_joint_rate) <= panda.control.vmax
    assert s.settle_time_s is not None and s.joint_limit_violation == 0.0


@ROBOTS
def test_swerve_fit_says_which_fit_it_used_and_its_figures():
    from swerve.cli import main

    out = io.StringIO()
    with redirect_stdout(out):
        assert main(["fit", "--scenario", str(ROOT / "scenarios" / "panda.toml")]) == 0
    text = out.getvalue()
    for words in ("plane fit", "e = [", "u = [", "colliding cells", "k = ", "clears the",
                  "fitted in", "references in this plane"):  # fmt: skip
        assert words in text
    assert "L = [" in text


def test_a_plane_region_given_by_hand_runs_with_the_plane_check(mid_link, tmp_path):
    """swerve fit's table, pasted into a scenario file, is a hand-given plane
    region: it loads, passes the run's checks and says its guarantee."""
    (f,) = plane_fit.fit_plane_regions(mid_link)
    path = tmp_path / "given.toml"
    path.write_text(MID_LINK.replace('[region]\nfit = "plane"\n', f.toml()))
    given = load_scenario(path)
    assert not given.fit.fit and plane.is_plane_region(given.regions[0])
    check_regions(given)
    assert plane.guarantee(given.regions) == "references in the plane"


def test_fit_true_takes_the_plane_fit_where_the_box_fit_does_not_serve(tmp_path):
    path = tmp_path / "auto.toml"
    path.write_text(MID_LINK.replace('fit = "plane"', "fit = true"))
    scenario = load_scenario(path)
    assert plane.is_plane_region(scenario.regions[0])
    from swerve.diagrams.fitting import fit_regions

    (f,) = fit_regions(scenario, mode=True)
    assert f.kind == "plane" and "no k > 1.2 fits" in f.instead_of
    assert "# the box fit does not serve: region.fit = 'box'" in f.notes()


def test_a_fit_mode_that_is_not_one_is_refused_naming_the_modes(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(MID_LINK.replace('fit = "plane"', 'fit = "plain"'))
    with pytest.raises(ValueError) as refused:
        load_scenario(path)
    assert "region.fit = 'plain'" in str(refused.value) and '"plane"' in str(refused.value)


def test_off_line_moves_an_ellipse_off_the_stretch_and_holds_the_old_one():
    """An obstacle centred on the reference's path has its ellipse centred on
    the stretch: moved off it along q and grown, it holds the old ellipse and
    the stretch passes its centre at rho >= 0.05."""
    ellipse = fit.Ellipse((0.1, 0.0), 0.5, 0.3, 0.3)
    moved = plane.off_line(ellipse, (-1.0, 1.2), 0.05)
    phi = np.linspace(-np.pi, np.pi, 720)
    old = np.stack([np.cos(phi), np.sin(phi)], axis=-1) @ np.linalg.inv(
        plane.ellipse_matrix(ellipse)
    ).T + np.asarray(ellipse.theta0)
    rho = np.linalg.norm((old - moved.theta0) @ plane.ellipse_matrix(moved).T, axis=1)
    assert rho.max() <= 1.0 + 1e-9
    region = EllipsoidRegion(theta0=moved.theta0, L=plane.ellipse_matrix(moved))
    assert plane.segment_rho_min(region, (-1.0, 0.0), (1.2, 0.0)) >= 0.05 - 1e-9
    assert plane.off_line(moved, (-1.0, 1.2), 0.05) == moved  # already off


def test_fit_true_names_a_broken_model_not_the_fits(tmp_path):
    """A model that cannot be used is the input's fault, not a refusal of
    both fits: fit = true names arm.urdf."""
    (tmp_path / "bad.urdf").write_text('<robot name="x"><link name="a"/>')
    path = tmp_path / "auto.toml"
    path.write_text(MID_LINK.replace("package://swerve/spatial_arm.urdf", "bad.urdf").replace(
        'fit = "plane"', "fit = true"))  # fmt: skip
    with pytest.raises(ScenarioError) as refused:
        load_scenario(path)
    assert "arm.urdf" in str(refused.value) and "neither fit" not in str(refused.value)


def test_a_plane_region_away_from_the_reference_is_refused_where_the_reference_hits(mid_link):
    """The fitted region moved 2.5 rad along joint 1: it deforms nothing near
    the sphere, and the reference, followed as it is there, hits it."""
    (f,) = plane_fit.fit_plane_regions(mid_link)
    theta0 = np.asarray(f.region.theta0) + [2.5, 0.0, 0.0]
    away = EllipsoidRegion(theta0=tuple(theta0), L=f.region.matrix, k=f.region.k)
    with pytest.raises(ScenarioError) as refused:
        check_regions(mid_link.replace(regions=[away]))
    assert "clearance -" in str(refused.value)


def test_the_plane_fit_names_a_waypoint_inside_the_obstacle(tmp_path):
    path = tmp_path / "pause.toml"
    path.write_text(
        MID_LINK.replace("times = [0.0, 1.0, 4.0]", "times = [0.0, 1.0, 2.5, 3.0, 4.0]").replace(
            "[-0.8, 0.3, 0.0], [0.8, 0.3, 0.0]]",
            "[0.0, 0.3, 0.0], [0.0, 0.3, 0.0], [-0.8, 0.3, 0.0], [0.8, 0.3, 0.0]]",
        )
    )
    with pytest.raises(ScenarioError) as refused:
        load_scenario(path)
    assert "pause.toml: reference.waypoints[1] = [0.0, 0.3, 0.0]" in str(refused.value)


def test_a_file_of_three_joints_without_a_region_names_the_region(tmp_path):
    """The default region is the paper's, of two joints: the refusal names
    the region the file left out and what to add, not the reference."""
    path = tmp_path / "no_region.toml"
    path.write_text(MID_LINK.replace('[region]\nfit = "plane"\n', ""))
    with pytest.raises(ScenarioError) as refused:
        load_scenario(path)
    message = str(refused.value)
    assert "region = 'absent'" in message and "fit = true" in message
    assert "a region of 3 joints" in message


def test_a_plane_fits_record_counts_its_segment_from_one(mid_link):
    """As the messages and the fit's table count it (the stretch from
    waypoint 1 to waypoint 2 is segment 2)."""
    (f,) = plane_fit.fit_plane_regions(mid_link)
    assert f.segment == 1 and f.as_dict()["segment"] == 2
    assert "segment 2 of the reference" in f.notes()


def test_a_refused_fit_is_cached_and_refused_again_with_its_message(tmp_path, monkeypatch):
    """The fit's refusal is kept beside the fits: the same inputs are refused
    again without fitting, with the same words."""
    monkeypatch.setenv("SWERVE_CACHE_DIR", str(tmp_path / "cache"))
    path = tmp_path / "inside.toml"
    path.write_text(
        MID_LINK.replace("[-0.8, 0.3, 0.0], [0.8, 0.3, 0.0]]", "[0.0, 0.3, 0.0], [0.8, 0.3, 0.0]]")
    )
    with pytest.raises(ScenarioError) as first:
        load_scenario(path)
    calls = []
    monkeypatch.setattr(plane_fit, "_fit_plane_regions", lambda *a: calls.append(a))
    with pytest.raises(ScenarioError) as again:
        load_scenario(path)
    assert str(again.value) == str(first.value) and not calls
    assert list((tmp_path / "cache").rglob("*-refused.json"))
