"""``swerve sweep``: the grid from options and from a file, the outputs written
whole, bad grids refused; and the random references' guarantees."""

import csv
import json

import numpy as np
import pytest
from cli_runner import swerve

from swerve.analysis.sweep import SweepGrid, grid_from_dict, random_references, reference_scenario
from swerve.diagrams import PAPER
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram
from swerve.systems.checks import ScenarioError
from swerve.systems.region import mu, psi0


def test_sweep_writes_its_table_csv_and_figure(tmp_path):
    (tmp_path / "grid.toml").write_text(
        'vmax = [2.0, 5.0]\nreferences = ["paper"]\nvariants = ["full", "governed"]\n'
    )
    done = swerve("sweep", "--grid", "grid.toml", "--out", "sw", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "| governed | 2 | 1 |" in done.stdout
    rows = list(csv.DictReader(open(tmp_path / "sw" / "sweep.csv")))
    assert [(r["variant"], float(r["vmax"])) for r in rows] == [
        ("full", 2.0),
        ("governed", 2.0),
        ("full", 5.0),
        ("governed", 5.0),
    ]
    governed = [r for r in rows if r["variant"] == "governed"]
    assert all(float(r["peak_over_vmax"]) <= 1.01 for r in governed)
    full_at_2 = next(r for r in rows if r["variant"] == "full" and r["vmax"] == "2.0")
    assert float(full_at_2["peak_over_vmax"]) > 1.1  # the paper's scheme breaks its promise here
    assert (tmp_path / "sw" / "sweep_peak_rate.png").stat().st_size > 10000
    # Options override the file; the folder is replaced only with --force.
    done = swerve("sweep", "--grid", "grid.toml", "--vmax", "3", "--out", "sw", cwd=tmp_path)
    assert done.returncode == 2 and "pass --force" in done.stderr
    done = swerve(
        "sweep",
        "--grid",
        "grid.toml",
        "--vmax",
        "3",
        "--out",
        "sw",
        "--force",
        "--json",
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert {r["vmax"] for r in json.loads(done.stdout)} == {3.0}


@pytest.mark.parametrize(
    "data, key",
    [
        ({"vmax": []}, "vmax"),
        ({"vmax": [0.0]}, "control.vmax[0]"),
        ({"references": ["moon"]}, "references"),
        ({"variants": ["fast"]}, "variants"),
        ({"random": -1}, "random"),
        ({"speed": 1}, "speed"),
    ],
)
def test_bad_grids_are_refused(data, key):
    with pytest.raises(ScenarioError) as caught:
        grid_from_dict(data)
    assert caught.value.key == key


def test_a_bad_grid_file_exits_2_and_writes_nothing(tmp_path):
    (tmp_path / "grid.toml").write_text("vmax = [1e9]\n")
    done = swerve("sweep", "--grid", "grid.toml", "--out", "sw", cwd=tmp_path)
    assert done.returncode == 2 and "grid.toml: control.vmax[0]" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.toml"]


def test_random_references_cross_s1_from_clear_starts_and_goals():
    region = PAPER.regions[0]
    refs = random_references(PAPER, n=10, seed=3)
    assert refs == random_references(PAPER, n=10, seed=3)  # deterministic
    assert refs != random_references(PAPER, n=10, seed=4)
    swerve_diagram = make_swerve_diagram(PAPER)
    for waypoints in refs:
        start, goal = np.array(waypoints[0]), np.array(waypoints[-1])
        for q in (start, goal):
            phi, r = psi0(region, q)
            assert r > region.k * mu(region, phi)  # outside S2
        segment = [start + u * (goal - start) for u in np.linspace(0, 1, 201)]
        assert min(r / mu(region, phi) for phi, r in (psi0(region, q) for q in segment)) < 1
        assert clearance_along(swerve_diagram, [start, goal]).min() > 0


def test_a_sweep_run_starts_on_its_reference():
    base = PAPER.replace(**{"initial.theta": (0.0, 0.1), "initial.theta_dot": (1.0, 0.0)})
    reverse = reference_scenario(base.replace(**{"reference.waypoints": ((3.14, 0.4),) * 3}), 2.0)
    assert reverse.theta_initial().tolist() == [3.14, 0.4]
    assert tuple(reverse.theta_dot_initial()) == (0, 0)


def test_runs_last_long_enough_at_low_vmax():
    assert reference_scenario(PAPER, 1.0).duration > reference_scenario(PAPER, 5.0).duration >= 6
    assert SweepGrid().vmaxes == (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
