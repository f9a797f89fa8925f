"""The bench counts its refused draws by reason: each problem index draws until
one passes its checks, and the draws refused on the way are what tells a user
where the method does not serve (swerve.analysis.bench)."""

import csv
import dataclasses
from pathlib import Path

from swerve.analysis import arm_problems, bench


def test_a_reason_masks_figures_and_keeps_the_sets_names():
    message = (
        "reference.waypoints[2] = [0.9, -0.3]: the arm there comes within 10 mm of an "
        "obstacle (the plane fit's margin): move the waypoint"
    )
    assert bench.refusal_reason(message) == (
        "reference.waypoints[#]: the arm there comes within # mm of an obstacle"
    )
    other = "reference.waypoints = '...': start or goal within 1.1 S2 for every k > 1.2"
    assert bench.refusal_reason(other) == (
        "reference.waypoints: start or goal within # S2 for every k > #"
    )


def test_an_index_that_finds_no_problem_gives_each_draws_reason():
    # Moves of 5-6 rad a joint leave the joints' limits on every draw: the
    # index is refused after MAX_DRAWS draws, each one counted.
    space = dataclasses.replace(arm_problems.ARMS["spatial_arm"], half_move=(5.0, 6.0))
    why: list = []
    assert arm_problems.draw_arm_problem(0, 0, space, 3, why) is None
    assert len(why) == arm_problems.MAX_DRAWS
    table = bench.refusal_table([(False, why)])
    assert table == [
        {
            "reason": "reference.waypoints: the reference leaves the joints' limits",
            "draws": arm_problems.MAX_DRAWS,
        }
    ]
    text = bench.draws_markdown([(False, why), (True, [])])
    assert text.startswith(
        f"1 problems from 2 indices (1 found none within their draws); "
        f"{arm_problems.MAX_DRAWS + 1} draws, {arm_problems.MAX_DRAWS} of them refused"
    )
    assert "| reference.waypoints: the reference leaves the joints' limits | 40 |" in text


def test_the_bench_folder_holds_the_refusals(tmp_path):
    draws: list = []
    drawn = bench.problems(2, seed=0, draws=draws)
    assert len(drawn) == 2 and sum(found for found, _ in draws) == 2
    # One index of the table refused three times, as a drawn stream gives it.
    draws.append((False, ["initial.theta = [1, 2]: the initial state collides with an obstacle"]))
    rows = [bench.run_task(i, data, "tracking") for i, data in enumerate(drawn)]
    out = bench.write_bench(tmp_path / "bench", drawn, rows, force=False, draws=draws)
    with open(out / "refusals.csv") as f:
        counted = list(csv.DictReader(f))
    assert counted == [
        {"reason": "initial.theta: the initial state collides with an obstacle", "draws": "1"}
    ]
    summary = (out / "summary.md").read_text()
    assert "2 problems from 3 indices (1 found none within their draws)" in summary


def test_problems_are_placed_as_the_arms_problem_space_says():
    from swerve.analysis.arm_problems import PLACEMENTS, space_of
    from swerve.diagrams.scenario import PAPER, Arm

    assert space_of(PAPER).placement == "ring"  # the paper's scenes: cylinders about its base
    thicker = PAPER.replace(arm=Arm(link_radius=0.06))
    assert space_of(thicker).placement == "ring" and space_of(thicker).arm == thicker.arm
    other = PAPER.replace(arm=Arm(urdf="package://swerve/three_link_arm.urdf"))
    assert space_of(other).placement == "on_arm"  # any other arm: spheres on it
    assert set(PLACEMENTS) == {"ring", "on_arm"}


def test_a_two_joint_arm_of_its_own_draws_spheres_and_writes_its_ellipse():
    """arm_b (two joints, not the paper's) takes the spheres on the arm; its
    regions come from the torus fit and are written as the ellipses they are."""
    from swerve.analysis.arm_problems import arm_of_file, draw_arm_problem, space_of
    from swerve.diagrams.scenario_file import scenario_from_dict

    base = arm_of_file(Path(__file__).resolve().parent.parent / "scenarios" / "arm_b.toml")
    assert space_of(base).placement == "on_arm"
    data = draw_arm_problem(0, 0, space_of(base), 2, [], fits=2)
    assert data is not None and {"a", "b", "phi0"} <= set(data["regions"][0])
    assert scenario_from_dict(data).regions[0].ellipse == tuple(
        data["regions"][0][key] for key in ("a", "b", "phi0")
    )
