"""Scenario files: the paper's file, overrides, and every bad input refused with a
clear message, exit code 2 and nothing written."""

import json
from pathlib import Path

import pytest
from cli_runner import swerve

from swerve.diagrams.scenario import PAPER
from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario
from swerve.diagrams.summary import Summary

REPO = Path(__file__).resolve().parents[1]
PAPER_TOML = (REPO / "scenarios" / "paper.toml").read_text()
VMAX_LINE = next(i for i, line in enumerate(PAPER_TOML.splitlines(), 1) if line.startswith("vmax"))


def test_the_paper_file_is_the_builtin_default():
    scenario = load_scenario(REPO / "scenarios" / "paper.toml")
    assert scenario == PAPER.replace(
        **{"initial.theta": (0.0, 0.1), "initial.theta_dot": (0.0, 0.0)}
    )


def edited(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def run_in(tmp_path, toml_text, *extra):
    """Runs `swerve simulate` on a scenario file in a folder of its own."""
    path = tmp_path / "scenario.toml"
    path.write_text(toml_text)
    return swerve("simulate", "--scenario", str(path), "--traces", "out.csv", *extra, cwd=tmp_path)


def test_a_scenario_file_runs_and_options_override_it(tmp_path):
    text = edited(PAPER_TOML, "duration = 6.0", "duration = 1.0")
    done = run_in(tmp_path, text, "--vmax", "4", "--json")
    assert done.returncode == 0, done.stderr
    summary = Summary(**json.loads(done.stdout))
    assert summary.vmax == 4.0 and summary.duration_s == pytest.approx(1.0)
    assert (tmp_path / "out.csv").read_text().startswith("t [s],")


BAD = [
    # (what, old text, new text, words the message must hold)
    ("k <= 1", "k = 2.0", "k = 1.0", ["region.k = 1.0", "> 1"]),
    ("a <= 0", "a = 1.78", "a = 0.0", ["region.a = 0.0", "> 0"]),
    ("b <= 0", "b = 0.42", "b = -0.42", ["region.b = -0.42", "> 0"]),
    ("link radius <= 0", "[arm]", "[arm]\nlink_radius = 0", ["arm.link_radius = 0", "> 0"]),
    ("vmax <= 0", "vmax = 5.0", "vmax = 0.0", ["control.vmax = 0.0", "> 0"]),
    ("gamma < 0", "gamma = [10.0, 5.0]", "gamma = [10.0, -5.0]", ["control.gamma", ">= 0"]),
    ("unstable PD", "kd = 30.0", "kd = -30.0", ["control.kd = -30.0", "stable error equation"]),
    ("unstable PD kp", "kp = 200.0", "kp = [200.0, 0.0]", ["control.kp = [200.0, 0.0]", "stable"]),
    (
        "times not increasing",
        "times = [0.0, 1.0, 4.0]",
        "times = [0.0, 1.0, 1.0]",
        ["reference.times = [0.0, 1.0, 1.0]", "strictly increasing"],
    ),
    (
        "lengths differ",
        "times = [0.0, 1.0, 4.0]",
        "times = [0.0, 1.0, 4.0, 5.0]",
        ["reference.waypoints", "one [theta1, theta2, ...] per time: 4 times"],
    ),
    (
        "initial state in S1",
        "theta = [0.0, 0.1]",
        "theta = [1.5, 0.1]",
        ["initial.theta = [1.5, 0.1]", "inside the obstacle region S1"],
    ),
    (
        "waypoint in S1",
        "[3.14, 0.4]]",
        "[1.6, 0.2]]",
        ["reference.waypoints[2] = [1.6, 0.2]", "inside the obstacle region S1"],
    ),
    (
        "starts in collision",
        "center = [0.0, 0.70]",
        "center = [0.55, 0.0]",
        ["initial.theta = [0.0, 0.1]", "starts in collision"],
    ),
    (
        "through theta0",
        "waypoints = [[0.0, 0.1], [0.0, 0.4], [3.14, 0.4]]",
        "waypoints = [[0.0, 0.0], [0.0, 0.0], [3.14, 0.0]]",
        ["reference.waypoints = [[0.0, 0.0], [3.14, 0.0]]", "passes through theta0"],
    ),
    (
        "unknown key",
        "vmax = 5.0",
        "vmx = 5.0",
        ["control.vmx", "unknown key; did you mean 'vmax'?"],
    ),
    ("unknown table", "[sensor]", "[sensors]", ["sensors", "did you mean 'sensor'?"]),
    ("wrong type", "vmax = 5.0", 'vmax = "fast"', ["control.vmax = 'fast'", "must be a number"]),
    (
        "wrong shape",
        "center = [0.0, 0.70]",
        "center = 0.7",
        ["obstacle.center = 0.7", "two numbers"],
    ),
    (
        "missing URDF",
        'urdf = "package://swerve/two_link_arm.urdf"',
        'urdf = "my_arm.urdf"',
        ["arm.urdf = 'my_arm.urdf'", "no such file"],
    ),
    ("NaN", "vmax = 5.0", "vmax = nan", ["control.vmax = nan", "finite"]),
    ("infinity", "[3.14, 0.4]]", "[inf, 0.4]]", ["reference.waypoints[2]", "finite"]),
    (
        "variant",
        'variant = "full"',
        'variant = "fast"',
        ["control.variant = 'fast'", "none, feedforward, full"],
    ),
    (
        "malformed TOML",
        "vmax = 5.0",
        "vmax = = 5.0",
        [
            "not valid TOML",
            f"(at line {VMAX_LINE}, column 8)",
        ],
    ),
]


@pytest.mark.parametrize("what, old, new, words", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_and_nothing_is_written(tmp_path, what, old, new, words):
    done = run_in(tmp_path, edited(PAPER_TOML, old, new))
    assert done.returncode == 2, (what, done.stdout, done.stderr)
    assert "scenario.toml" in done.stderr
    for word in words:
        assert word in done.stderr, (what, done.stderr)
    assert done.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.toml"]


def test_paper_refuses_a_bad_scenario_before_writing(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(edited(PAPER_TOML, "k = 2.0", "k = 0.5"))
    done = swerve("paper", "--scenario", str(path), "--out", "report", cwd=tmp_path)
    assert done.returncode == 2
    assert "region.k = 0.5" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.toml"]


def test_a_missing_scenario_file(tmp_path):
    done = swerve("simulate", "--scenario", "nope.toml", cwd=tmp_path)
    assert done.returncode == 2 and "nope.toml: no such scenario file" in done.stderr
    with pytest.raises(ScenarioFileError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_a_relative_urdf_resolves_against_the_scenario_file(tmp_path):
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "arm.urdf").write_text((REPO / "urdf" / "two_link_arm.urdf").read_text())
    path = tmp_path / "s.toml"
    path.write_text(
        edited(PAPER_TOML, 'urdf = "package://swerve/two_link_arm.urdf"', 'urdf = "arms/arm.urdf"')
    )
    assert load_scenario(path).arm.urdf == str((tmp_path / "arms" / "arm.urdf").resolve())


def test_a_failed_run_stops_clearly_and_keeps_its_traces(tmp_path):
    # A controller that believes the arm 20 times lighter than it is drives it
    # deep into S1, where psi is singular: the run is stopped, not left to hang.
    text = edited(PAPER_TOML, "model_scale = 1.0", "model_scale = 0.05")
    done = run_in(tmp_path, text, "--json")
    assert done.returncode == 1
    assert "stopped at t = " in done.stderr and "deep inside S1" in done.stderr
    summary = Summary(**json.loads(done.stdout))
    assert summary.failure and summary.entered_s1 is True
    rows = (tmp_path / "out.csv").read_text().splitlines()
    assert rows[0].startswith("t [s],") and len(rows) > 20


def test_a_failed_run_without_traces_option_saves_them_anyway(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(edited(PAPER_TOML, "model_scale = 1.0", "model_scale = 0.05"))
    done = swerve("simulate", "--scenario", str(path), cwd=tmp_path)
    assert done.returncode == 1
    saved = list((tmp_path / "results" / "failed").iterdir())
    assert len(saved) == 1 and saved[0].suffix == ".csv"
    assert f"traces written to {Path('results', 'failed', saved[0].name)}" in done.stderr


def test_traces_are_not_overwritten_without_force(tmp_path):
    (tmp_path / "out.csv").write_text("precious")
    done = run_in(tmp_path, PAPER_TOML)
    assert done.returncode == 2 and "pass --force" in done.stderr
    assert (tmp_path / "out.csv").read_text() == "precious"
