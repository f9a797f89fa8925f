"""The checks every run passes before it starts (docs/reading.md, section 8), for a fitted or
a hand-given region: each refuses with its message, exit 2 and nothing written;
and the region fitted from the geometry on the paper's obstacle."""

import math
from pathlib import Path

import numpy as np
import pytest
from cli_runner import swerve

from swerve.diagrams import PAPER, simulate
from swerve.diagrams.fitting import check_regions, fit_region, k_for_reference
from swerve.diagrams.summary import Summary
from swerve.diagrams.torus_grid import torus_clearance
from swerve.systems.checks import ScenarioError
from swerve.systems.region import in_s1

REPO = Path(__file__).resolve().parents[1]
PAPER_TOML = (REPO / "scenarios" / "paper.toml").read_text()
ARM = (REPO / "urdf" / "two_link_arm.urdf").read_text()


def edited(*pairs, text=PAPER_TOML):
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


CASES = [
    # (check, edits of scenarios/paper.toml, words of the message)
    ("(a) coverage", [("a = 1.78", "a = 1.5")], ["S1 covers only", "fit = true"]),
    (
        "(b) wraps",
        [
            ("center = [0.0, 0.70]", "center = [0.0, 0.40]"),
            ("theta = [0.0, 0.1]", "theta = [-1.5, 0.1]"),
            (
                "waypoints = [[0.0, 0.1], [0.0, 0.4], [3.14, 0.4]]",
                "waypoints = [[-1.5, 0.1], [-1.5, 0.4], [-1.4, 0.4]]",
            ),
        ],
        ["wraps around the torus", "does not apply"],
    ),
    ("(c) 2 pi square", [("k = 2.0", "k = 3.0")], ["beyond the 2 pi square"]),
    (
        "(d) start in S2",
        [
            ("theta = [0.0, 0.1]", "theta = [2.6, -0.5]"),
            ("waypoints = [[0.0, 0.1],", "waypoints = [[2.6, -0.5],"),
        ],
        ["initial.theta = [2.6, -0.5]", "lies inside S2", "lower region.k below 1.58"],
    ),
    (
        "(d) goal in S2",
        [("[3.14, 0.4]]", "[2.6, -0.5]]")],
        ["reference.waypoints[2] = [2.6, -0.5]", "lies inside S2", "psi^-1(P(goal))"],
    ),
    (
        "(e) a 2 pi copy",
        [("[3.14, 0.4]]", f"[{math.pi / 2 + 2 * math.pi}, 0.1]]")],
        ["reference.waypoints[2]", "2 pi copy of the obstacle region S1"],
    ),
]


@pytest.mark.parametrize("what, edits, words", CASES, ids=[c[0] for c in CASES])
def test_each_check_refuses_with_exit_2_and_nothing_written(tmp_path, what, edits, words):
    (tmp_path / "s.toml").write_text(edited(*edits))
    done = swerve("simulate", "--scenario", "s.toml", "--traces", "t.csv", cwd=tmp_path)
    assert done.returncode == 2, (what, done.stderr)
    for word in words:
        assert word in done.stderr, (what, done.stderr)
    assert "Traceback" not in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


@pytest.mark.parametrize(
    "old, new, words",
    [
        (
            '<joint name="joint2" type="revolute">',
            '<joint name="joint2" type="prismatic">',
            "joint2 is a prismatic joint",
        ),
        (
            '<joint name="joint2" type="revolute">',
            '<joint name="joint2" type="floating">',
            "body link2 is free",
        ),
    ],
    ids=["prismatic", "floating"],
)
def test_f_an_arm_of_other_joints_is_refused_naming_the_joint(tmp_path, old, new, words):
    urdf = ARM.replace(old, new, 1)
    if "floating" in new:  # Drake drops the joint: its transmission must go too
        head, tail = urdf.split('<transmission name="joint2_transmission"', 1)
        urdf = head + tail.split("</transmission>", 1)[1]
    (tmp_path / "arm.urdf").write_text(urdf)
    (tmp_path / "s.toml").write_text(
        edited(('urdf = "package://swerve/two_link_arm.urdf"', 'urdf = "arm.urdf"'))
    )
    done = swerve("simulate", "--scenario", "s.toml", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert words in done.stderr and "revolute joints" in done.stderr, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.urdf", "s.toml"]


def test_f_a_tilted_joint_is_an_arm_like_any_other(tmp_path):
    """A 2-joint arm need not be planar: its region is measured in 3-D; this
    one's obstacle image wraps around the torus, which the region check says."""
    head, tail = ARM.split('<joint name="joint2"', 1)
    urdf = (
        head
        + '<joint name="joint2"'
        + tail.replace('<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>', 1)
    )
    (tmp_path / "arm.urdf").write_text(urdf)
    (tmp_path / "s.toml").write_text(
        edited(('urdf = "package://swerve/two_link_arm.urdf"', 'urdf = "arm.urdf"'))
    )
    done = swerve("simulate", "--scenario", "s.toml", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "revolute" not in done.stderr and "wraps around the torus" in done.stderr


def test_the_python_simulate_checks_too():
    with pytest.raises(ScenarioError, match="beyond the 2 pi square"):
        simulate(PAPER.replace(**{"region.k": 3.0}), duration=0.1)


def test_the_papers_hand_region_passes():
    checks = check_regions(PAPER)
    assert checks.guarantee == "every reference" and checks.coverage >= 0.99
    assert simulate(PAPER, duration=0.05).checks == checks  # the run's record keeps them


def test_k_is_lowered_for_a_reference_that_starts_in_s2():
    b = PAPER.replace(**{"reference.waypoints": ((2.6, -0.5), (2.6, -0.5), (0.4, 0.6))})
    with pytest.raises(ScenarioError, match="lies inside S2"):
        check_regions(b)
    lowered = k_for_reference(b)
    assert 1.0 < lowered.regions[0].k < 1.6
    check_regions(lowered)


def test_the_fit_on_the_papers_obstacle():
    fitted = fit_region(PAPER)
    region = fitted.region
    assert np.allclose(region.theta0, (math.pi / 2, 0.0), atol=0.02)
    assert region.a >= region.b and -math.pi / 2 < region.phi0 <= math.pi / 2
    assert fitted.area <= 1.10 * 2.349
    assert fitted.coverage == 1.0 and 1.0 < region.k <= 2.0
    # Coverage on an independent, finer, offset grid: every colliding pose is in S1.
    axis, clearance = torus_clearance(PAPER, 601)
    grid = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    theta0 = np.asarray(region.theta0)
    colliding = theta0 + (grid[clearance.ravel() < 0] - theta0 + math.pi) % (2 * math.pi) - math.pi
    assert len(colliding) > 1000
    assert all(in_s1(region, q) for q in colliding)


def test_a_fitted_scenario_file_runs(tmp_path):
    done = swerve(
        "simulate",
        "--scenario",
        str(REPO / "scenarios" / "paper_fitted.toml"),
        "--json",
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    import json

    s = Summary(**json.loads(done.stdout))
    assert not s.collided and s.settle_time_s < 4.5


def test_fit_prints_a_region_table_ready_to_paste(tmp_path):
    done = swerve("fit", "--out", "region.toml", "--verify", "450", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "[region]" in done.stdout and "limited by" in done.stdout
    # The hand region misses some of the obstacle at its tips; the fitted one none.
    assert "the fitted S1 covers 100.00 %, the scenario's own S1 99." in done.stdout
    import tomllib

    table = tomllib.loads((tmp_path / "region.toml").read_text())["region"]
    assert set(table) == {"theta0", "a", "b", "phi0", "k"}


FITTED = {
    "cylinder at (0.35, 0.60)": (
        "paper_fitted.toml",
        [("center = [0.0, 0.70]", "center = [0.35, 0.60]")],
    ),
    "cylinder r 0.12 at (-0.3, 0.55)": (
        "paper_fitted.toml",
        [("center = [0.0, 0.70]", "center = [-0.3, 0.55]"), ("radius = 0.09", "radius = 0.12")],
    ),
    "box": ("own_obstacle.toml", []),
    "the second arm": ("arm_b.toml", []),
}


@pytest.mark.parametrize("name", list(FITTED))
def test_fitted_scenarios_beyond_the_paper_avoid_and_settle(tmp_path, name):
    from swerve.diagrams.scenario_file import load_scenario

    file, edits = FITTED[name]
    path = tmp_path / file
    path.write_text(edited(*edits, text=(REPO / "scenarios" / file).read_text()))
    scenario = load_scenario(path)
    s = simulate(scenario, variant="full").summary
    assert s.reference_min_clearance_m < 0  # the reference itself would collide
    assert not s.collided and s.min_clearance_m > 0
    assert s.settle_time_s is not None
    assert s.settle_time_s <= scenario.path().end_time + 1.0


def test_torus_components_join_across_the_seams_and_detect_wrapping():
    from swerve.systems.fit import torus_components, unwrap_component

    grid = np.zeros((20, 20), dtype=bool)
    grid[0:2, 5:8] = grid[18:20, 5:8] = True  # one blob across the theta1 seam
    grid[10:12, 19] = grid[10:12, 0] = True  # one across the theta2 seam
    labels, count = torus_components(grid)
    assert count == 2
    cells = unwrap_component(labels, labels[0, 5])
    assert cells is not None and np.ptp(cells[:, 0]) == 3  # contiguous once unwrapped
    band = np.zeros((20, 20), dtype=bool)
    band[:, 7] = True  # every theta1 at one theta2: wraps around the torus
    labels, count = torus_components(band)
    assert count == 1 and unwrap_component(labels, 1) is None


def test_the_moved_obstacle_is_refused_with_the_way_out(tmp_path):
    (tmp_path / "s.toml").write_text(edited(("center = [0.0, 0.70]", "center = [0.35, 0.60]")))
    done = swerve("simulate", "--scenario", "s.toml", cwd=tmp_path)
    assert done.returncode == 2
    assert "S1 covers only" in done.stderr and "fit = true" in done.stderr


def test_the_torus_fit_accepts_no_k_of_k_min_or_less_as_every_fit():
    from swerve.systems.fit import K_MIN

    with pytest.raises(ScenarioError, match=f"no k > {K_MIN:g} fits") as refused:
        fit_region(PAPER, k=1.1)  # a k the paper's rule (k > 1) would take
    assert refused.value.key == "region.k"
    assert fit_region(PAPER, k=1.3).region.k == 1.3
