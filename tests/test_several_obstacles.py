"""Several obstacles (docs/reading.md, section 9): [[obstacles]] and [[regions]], one
fitted region per joint-space component kept apart from the others, the checks
per region and pairwise, psi = P o D in the closed loop, the variants that
support it, the report, and a seeded subset of the random scenes' check."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from cli_runner import swerve

from swerve.analysis.scenes import PEAK_MAX, SETTLED, run_scenes, summarize_scenes, toml_text
from swerve.diagrams.fitting import check_regions, fit_regions
from swerve.diagrams.run import simulate
from swerve.diagrams.scenario import PAPER, Obstacle
from swerve.diagrams.scenario_file import load_scenario, read_toml, scenario_from_dict
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram
from swerve.systems import fit
from swerve.systems.checks import ScenarioError

REPO = Path(__file__).resolve().parents[1]
TWO = REPO / "scenarios" / "two_obstacles.toml"


@pytest.fixture(scope="module")
def two():
    return load_scenario(TWO)


def _data(**tables):
    data = read_toml(TWO)
    for key, value in tables.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


def test_every_component_gets_its_own_region_kept_apart(two):
    assert len(two.obstacles) == 2 and len(two.regions) == 2
    first, second = two.regions
    assert not fit.overlap(first, first.k, second, second.k)
    assert all(r.k > fit.K_MIN for r in two.regions)
    fits = fit_regions(two, grid=two.fit.grid)
    assert [f.obstacles for f in fits] == [(0,), (1,)]
    assert all(f.coverage == 1.0 for f in fits)
    check_regions(two)  # the checks every run makes pass


def test_one_table_of_obstacles_is_the_single_obstacle():
    data = read_toml(REPO / "scenarios" / "paper.toml")
    single = scenario_from_dict(data)
    obstacle = data.pop("obstacle")
    data["obstacles"] = [obstacle]
    assert scenario_from_dict(data) == single
    assert single.obstacles == PAPER.obstacles and single.regions == PAPER.regions


def test_the_diagram_holds_every_obstacle(two):
    swerve = make_swerve_diagram(two)
    names = [
        swerve.plant.GetModelInstanceName(m)
        for m in map(type(swerve.arm), range(swerve.plant.num_model_instances()))
    ]
    assert "obstacle" in names and "obstacle_1" in names
    # The arm straight at each cylinder's bearing touches it: the clearance
    # measures both.
    for o in two.obstacles:
        bearing = float(np.arctan2(o.center[1], o.center[0]))
        assert clearance_along(swerve, [[bearing, 0.0]])[0] < 0


def test_the_paper_variants_of_several_regions(two):
    """full is refused (its scales need one region); the others run without
    a collision where the reference itself collides, governed within V_max."""
    with pytest.raises(ScenarioError, match="use one of none, feedforward, governed"):
        make_swerve_diagram(two, variant="full")
    with pytest.raises(ScenarioError, match="control.variant = 'full'"):
        simulate(two.replace(**{"control.variant": "full"}))
    for variant in ("none", "feedforward", "governed"):
        s = simulate(two, variant=variant).summary
        assert s.reference_min_clearance_m < -0.1
        assert not s.collided and s.min_clearance_m > 0.005
        assert s.final_error_rad < 1e-6
    assert max(s.max_joint_rate) <= two.control.vmax


def test_the_identity_output_map_runs_the_same_scene(two):
    s = simulate(two.replace(**{"control.output_map": "identity"})).summary
    assert not s.collided and max(s.max_joint_rate) <= two.control.vmax
    assert s.final_error_rad < 1e-6


ERRORS = [
    (
        dict(obstacle={"center": [0.0, 0.7], "radius": 0.09}),
        r"give either one \[obstacle\] table or \[\[obstacles\]\] tables",
    ),
    (dict(obstacles=[{"center": [0.45, 0.536], "radius": -1.0}]), r"obstacles\[0\]\.radius"),
    (
        dict(obstacles=[{"center": [0.45, 0.536]}, {"center": [0.5, 0.5], "radius": -1.0}]),
        r"obstacles\[1\]\.radius = -1.0: must be a number > 0",
    ),
    (dict(obstacles=[{"centre": [0.45, 0.536]}]), r"obstacles\[0\]\.centre.*did you mean 'center'"),
    (dict(obstacles=3), r"must be an array of tables: one \[\[obstacles\]\] table"),
    (dict(obstacles=[{"center": [0.0, 0.7 + 0.01 * i]} for i in range(9)]), "at most 8 obstacles"),
    (
        dict(region=None, regions=[{"theta0": [0.9, 0.0], "a": 1.8, "b": 0.4, "foo": 1}]),
        r"regions\[0\]\.foo",
    ),
    (
        dict(region=None, regions=[{"theta0": [0.9, 0.0], "a": -1.8}]),
        r"regions\[0\]\.a = -1.8",
    ),
    (
        dict(regions=[{"theta0": [0.9, 0.0], "a": 1.8, "b": 0.4}]),
        r"give either one \[region\] table or \[\[regions\]\]",
    ),
]


@pytest.mark.parametrize("tables, message", ERRORS, ids=[m for _, m in ERRORS])
def test_bad_tables_are_refused_with_their_key(tables, message):
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict(_data(**tables))


def _with_k(two, *ks):
    return two.replace(
        regions=[dataclasses.replace(r, k=k) for r, k in zip(two.regions, ks, strict=True)]
    )


def test_regions_whose_s2_meet_are_refused(two):
    # Each k alone keeps the start and the goal outside (1.63 and 1.84 would).
    with pytest.raises(ScenarioError, match=r"their S2 meet.*lower regions\[0\]\.k"):
        check_regions(_with_k(two, 1.6, 1.8))


def test_regions_whose_s1_meet_are_refused_as_too_close(two):
    first, second = two.regions
    moved = dataclasses.replace(first, theta0=(first.theta0[0] + 0.6, 0.0), k=1.05)
    with pytest.raises(ScenarioError, match="their S1 meet too.*too close in joint space"):
        check_regions(two.replace(regions=[first, moved]))


def test_a_goal_inside_the_second_s2_is_refused(two):
    second = two.regions[1]
    phi = 0.5
    r = 1.3 * float(fit.mu_of(second, phi))  # beyond S1, inside S2 (k = 1.73)
    goal = tuple(np.array(second.theta0) + r * np.array([np.cos(phi), np.sin(phi)]))
    s = two.replace(**{"reference.waypoints": (*two.reference.waypoints[:-1], goal)})
    with pytest.raises(ScenarioError, match=r"inside S2 of regions\[1\].*regions\[1\]\.k"):
        check_regions(s)


def test_obstacles_too_close_in_joint_space_are_refused_naming_them():
    data = _data(
        obstacles=[
            {"center": [0.45, 0.536], "radius": 0.09},
            {"center": [0.535, 0.44], "radius": 0.02},
        ]
    )
    # Images that touch make one component, with one region...
    assert len(scenario_from_dict(data).regions) == 1
    # ... images apart whose regions cannot be kept apart are refused.
    data["obstacles"][1] = {"center": [-0.2394, 0.6578], "radius": 0.09}  # 110 degrees
    with pytest.raises(ScenarioError, match=r"obstacles\[0\] and obstacles\[1\] are too close"):
        scenario_from_dict(data)


def test_the_cli_refuses_full_for_several_regions(tmp_path):
    out = swerve("simulate", "--scenario", str(TWO), "--variant", "full", cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert "defined for one ellipse region" in out.stderr and "Traceback" not in out.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_report_of_several_obstacles(tmp_path, two):
    from swerve.analysis.report import write_paper_report

    out, runs = write_paper_report(
        tmp_path / "two", scenario=two, animation=False, progress=lambda *_: None
    )
    assert list(runs) == ["none", "feedforward", "governed"]
    text = (out / "report.md").read_text()
    assert "2 obstacles, 2 regions" in text and "governed variant" in text
    assert (out / "fig4_joint_space.png").stat().st_size > 10_000


def test_the_meshcat_replay_shows_every_obstacle_and_its_padded_region(two):
    from pydrake.geometry import StartMeshcat

    from swerve.analysis.animation import draw_padded_regions

    meshcat = StartMeshcat()
    paths = draw_padded_regions(meshcat, two)
    assert len(paths) == 2 and all(meshcat.HasPath(p) for p in paths)
    swerve = make_swerve_diagram(two, meshcat=meshcat)  # the obstacles come from SceneGraph
    swerve.diagram.ForcedPublish(swerve.diagram.CreateDefaultContext())
    assert meshcat.HasPath("visualizer/obstacle") and meshcat.HasPath("visualizer/obstacle_1")


SUBSET = 8


@pytest.fixture(scope="module")
def scenes():
    return run_scenes(SUBSET, seed=0, output_maps=("polar", "identity"))


def test_random_scenes_avoid_every_obstacle_within_vmax(scenes):
    """The random scenes' check (docs/several_obstacles.md) on a seeded subset:
    no collision, peak rate at most 1.01 V_max, at least 95 % settled within 0.05 rad; the refused
    scenes are never run."""
    _, rows = scenes
    ran = [r for r in rows if not r["refused"]]
    assert len(ran) >= 14  # 7 of the 8 scenes, in both output maps
    assert sum(r["obstacles"] >= 3 for r in ran) >= 2
    assert sum(r["reference_min_clearance_m"] < 0 for r in ran) >= len(ran) // 2
    for r in ran:
        assert not r["collided"], r
        assert r["peak_over_vmax"] <= PEAK_MAX, r
    assert sum(r["final_error_rad"] <= SETTLED for r in ran) >= 0.95 * len(ran)
    for r in rows:
        if r["refused"]:
            assert "cannot be kept apart" in r["refused"] and "peak_over_vmax" not in r
    summary = summarize_scenes(rows)
    assert {s["output_map"] for s in summary} == {"polar", "identity"}
    assert all(s["scenes"] == SUBSET for s in summary)


def test_a_scene_file_reruns_the_same_run(scenes, tmp_path):
    scene_list, rows = scenes
    scene = next(s for s in scene_list if s.data is not None)
    path = tmp_path / "scene.toml"
    path.write_text(toml_text(scene.data))
    again = simulate(load_scenario(path)).summary
    row = next(r for r in rows if r["scene"] == scene.index and r["output_map"] == "polar")
    assert max(again.max_joint_rate) / again.vmax == pytest.approx(row["peak_over_vmax"])
    assert again.min_clearance_m == pytest.approx(row["min_clearance_m"])


def test_scenes_are_deterministic(scenes):
    # Drawn again, scene 3 of seed 0 is the one the scenes' run drew (and
    # fitted: the grids are at hand); scene 4 is another.
    from swerve.analysis.scenes import random_scene

    scene_list, _ = scenes
    assert random_scene(3, 0) == scene_list[3] and scene_list[3].index == 3
    assert scene_list[3].data is not None and scene_list[3].data != scene_list[4].data
    assert isinstance(random_scene(3, 0).scenario().obstacles[0], Obstacle)


def test_a_sweep_of_several_regions_refuses_full_before_any_run(tmp_path):
    out = swerve(
        "sweep",
        "--scenario",
        str(TWO),
        "--references",
        "paper",
        "--vmax",
        "2",
        "--out",
        "sw",
        cwd=tmp_path,
    )
    assert out.returncode == 2 and "variants = 'full'" in out.stderr, out.stderr
    assert "[1/" not in out.stderr  # nothing ran
    assert list(tmp_path.iterdir()) == []


# --- the one rule that keeps S2 apart ----------------------------------------------


def test_keep_apart_lowers_both_k_by_one_share_until_apart():
    def meet(i, j, k_i, k_j):  # two S2 of radius k about centres 3 apart
        return k_i + k_j >= 3.0

    ks, shrunk = fit.keep_apart([2.0, 2.0], meet, 1.2)
    assert shrunk == [(0, 1)] and ks[0] == ks[1] and 1.2 < ks[0] < 1.5
    assert fit.keep_apart([1.4, 1.4], meet, 1.2) == ([1.4, 1.4], [])
    with pytest.raises(ValueError) as refused:
        fit.keep_apart([2.0, 2.0], lambda i, j, a, b: a + b >= 2.0, 1.0)
    assert refused.value.args == (0, 1)


@dataclasses.dataclass(frozen=True)
class _Fit:
    region: object
    k_bound: str
    obstacles: tuple


def _circle(centre, k: float = 2.0):
    from swerve.systems.ellipsoid import EllipsoidRegion

    return EllipsoidRegion(theta0=tuple(centre), L=np.eye(2), k=k)


def test_the_box_and_plane_fits_keep_their_regions_apart_by_the_same_rule():
    from swerve.diagrams.joint_fit import K_MIN, kept_apart

    fits = [_Fit(_circle((0.0, 0.0)), "k <= 2", (0,)), _Fit(_circle((3.0, 0.0)), "k <= 2", (1,))]
    apart = kept_apart(fits)
    assert all(K_MIN < f.region.k < 1.5 for f in apart)
    assert [f.k_bound for f in apart] == ["regions 0 and 1 kept apart"] * 2
    three = fits + [_Fit(_circle((6.0, 0.0)), "k <= 2", (2,))]
    assert [f.k_bound for f in kept_apart(three)][1] == "regions 1 and 2 kept apart"  # the last
    # S1 that meet, S2 that meet at K_MIN, and S2 that part only at K_MIN itself
    # (at t = 0 of the bisection: no k > K_MIN) are refused.
    for second in ((1.5, 0.0), (2 * K_MIN, 0.0), (2 * K_MIN + 1e-3, 0.0)):
        close = [fits[0], _Fit(_circle(second), "k <= 2", (1,))]
        with pytest.raises(ScenarioError, match="too close in joint space"):
            kept_apart(close)
