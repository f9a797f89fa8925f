"""The failure-path promises on the paths the others do not cover: the Python
API checks its arguments before Drake sees them, a list option takes each value
once, a command that would run nothing refuses, a deadline stops a command
whole, a closed terminal leaves nothing, and odd files are refused or read."""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path

import pytest
from cli_runner import swerve, swerve_process
from test_failure_paths import PAPER_TOML, complete_traces, names, no_traceback, start

from swerve.diagrams import PAPER, add_swerve_controller, make_swerve_diagram, simulate
from swerve.diagrams.fitting import check_regions, fit_regions
from swerve.diagrams.region_fit import coverage
from swerve.diagrams.scenario import Obstacle
from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario
from swerve.diagrams.swerve_diagram import clearance_along
from swerve.systems.checks import ScenarioError


@pytest.mark.parametrize(
    "call, key",
    [
        (lambda: make_swerve_diagram(PAPER, variant="full", log_period=-1), "log_period"),
        (lambda: make_swerve_diagram(PAPER, log_period=math.nan), "log_period"),
        (lambda: make_swerve_diagram(PAPER, meshcat=5), "meshcat"),
        (lambda: make_swerve_diagram(PAPER, controller_plant="arm"), "controller_plant"),
        (lambda: make_swerve_diagram(None), "scenario"),
        (lambda: make_swerve_diagram(PAPER, variant="fast"), "variant"),
        (lambda: simulate(None), "scenario"),
        (lambda: simulate(PAPER, meshcat=5), "meshcat"),
        (lambda: PAPER.replace(obstacles=[]), "obstacles"),
        (lambda: PAPER.replace(obstacles="x"), "obstacles"),
        (lambda: PAPER.replace(obstacles=[Obstacle(radius=-1.0)]), "obstacle.radius"),
        (lambda: PAPER.replace(**{"reference.waypoints": ((0.0, 1e9),) * 3}), "waypoints"),
        (lambda: fit_regions(PAPER, grid=-3), "region.grid"),
        (lambda: fit_regions(PAPER, margin=math.nan), "region.margin"),
        (lambda: fit_regions("paper"), "scenario"),
        (lambda: coverage(PAPER, grid=1.5), "region.grid"),
        (lambda: check_regions(None), "scenario"),
        (lambda: add_swerve_controller(None, None, None, PAPER), "builder"),
        (lambda: load_scenario(None, {"control.speed": (1.0, "--speed")}), "control.speed"),
    ],
)
def test_the_python_api_refuses_bad_arguments_by_name(call, key):
    # A ValueError naming the argument, not pydrake's TypeError or an abort.
    with pytest.raises((ScenarioError, ScenarioFileError), match=key.replace(".", r"\.")):
        call()


def test_clearance_along_checks_its_poses():
    swerve_diagram = make_swerve_diagram(PAPER, log_period=None)
    assert clearance_along(swerve_diagram, [[0.0, 0.1]])[0] == pytest.approx(0.4)
    for bad in ([[0.0, 0.1, 0.2]], "x", [[math.nan, 0.0]]):
        with pytest.raises(ScenarioError, match="thetas"):
            clearance_along(swerve_diagram, bad)


@pytest.mark.parametrize(
    "args, option",
    [
        (["sweep", "--vmax", "5", "5"], "--vmax"),
        (["sweep", "--variants", "full", "full"], "--variants"),
        (["sweep", "--references", "paper", "paper"], "--references"),
        (["scenes", "--obstacles", "2", "2"], "--obstacles"),
        (["scenes", "--variants", "governed", "governed"], "--variants"),
        (["scenes", "--output-maps", "polar", "polar"], "--output-maps"),
        (["bench", "--methods", "governed", "governed"], "--methods"),
    ],
)
def test_a_value_given_twice_is_refused(tmp_path, args, option):
    done = swerve(*args, "--out", "out", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert f"argument {option}:" in done.stderr and "given twice" in done.stderr
    assert names(tmp_path) == []


def test_a_grid_file_with_a_value_twice_is_refused(tmp_path):
    (tmp_path / "grid.toml").write_text("vmax = [5.0, 5.0]\n")
    done = swerve("sweep", "--grid", "grid.toml", "--out", "out", cwd=tmp_path)
    assert done.returncode == 2 and "given twice" in done.stderr
    assert names(tmp_path) == ["grid.toml"]


def test_a_sweep_that_would_run_nothing_is_refused(tmp_path):
    done = swerve("sweep", "--random", "0", "--references", "random", "--out", "o", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "--random" in done.stderr and "run nothing" in done.stderr
    assert names(tmp_path) == [] and no_traceback(done)


def test_a_deadline_stops_limits_whole(tmp_path):
    # Where the 2 s run out depends on the machine's speed (in the first case's
    # run, which then keeps its traces, or before it): what holds wherever is
    # the exit code, no table, and at most that run's traces, whole.
    done = swerve("limits", "--max-wall-s", "2", cwd=tmp_path)
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().splitlines()[-1].endswith("; nothing written"), done.stderr
    assert "internal error" not in done.stderr and no_traceback(done)
    assert done.stdout == ""  # no table of runs the deadline cut
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert len(written) <= 1 and all(p.parent == Path("results/failed") for p in written)
    for path in written:
        complete_traces(tmp_path / path)


def test_a_closed_terminal_leaves_nothing(tmp_path):
    process = start("simulate", "--duration", "600", "--traces", "t.csv", cwd=tmp_path)
    time.sleep(3.0)
    process.send_signal(signal.SIGHUP)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 129, err
    assert err.strip() == "swerve simulate: hung up, nothing written"
    assert names(tmp_path) == []


def test_a_fifo_is_refused_at_once(tmp_path):
    os.mkfifo(tmp_path / "pipe.toml")
    started = time.monotonic()
    # In a process of its own: a command that blocked on the FIFO would be stopped by the timeout.
    done = swerve_process("simulate", "--scenario", "pipe.toml", cwd=tmp_path, timeout=60)
    assert done.returncode == 2 and "not a regular file" in done.stderr
    assert time.monotonic() - started < 30


def test_a_file_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + PAPER_TOML.encode())
    assert load_scenario(path) == load_scenario(Path(__file__).parents[1] / "scenarios/paper.toml")


def test_a_start_in_collision_is_named_when_the_region_is_fitted(tmp_path):
    text = PAPER_TOML.replace("[region]", "[region]\nfit = true\n[unused]", 1)
    lines = [ln for ln in text.splitlines() if not ln.startswith(("theta0", "a ", "b ", "phi0"))]
    text = "\n".join(lines).replace("\n[unused]", "").replace("k = 2.0", "")
    text = text.replace("theta = [0.0, 0.1]", "theta = [1.5707, 0.0]")
    (tmp_path / "s.toml").write_text(text)
    done = swerve("simulate", "--scenario", "s.toml", cwd=tmp_path)
    assert done.returncode == 2
    assert "initial.theta = [1.5707, 0.0]: the arm starts in collision" in done.stderr
    assert "region.k" not in done.stderr


@pytest.mark.parametrize(
    "table, key",
    [
        ("[obstacle]\ncenter = [0.0, 0.7]\nradius = 0.09\nyaw = 0.3\n", "obstacle.yaw"),
        (
            '[obstacle]\nshape = "box"\ncenter = [0.0, 0.7]\nsize = [0.1, 0.1]\nradius = 0.1\n',
            "obstacle.radius",
        ),
    ],
)
def test_a_key_of_the_other_shape_is_refused(tmp_path, table, key):
    text = PAPER_TOML.replace(
        "[obstacle]\ncenter = [0.0, 0.70]                # the cylinder's "
        "axis in the base frame, m\nradius = 0.09                       "
        "# m\n",
        table,
    )
    assert table in text
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ScenarioFileError, match=key.replace(".", r"\.") + ".*applies to shape"):
        load_scenario(tmp_path / "s.toml")


@pytest.mark.parametrize("delay", [0.3, 0.8])
def test_ctrl_c_while_the_command_is_still_starting_prints_one_line(tmp_path, delay):
    # Before main() installs its handlers, while numpy and pydrake import.
    process = start("simulate", "--duration", "100", "--traces", "t.csv", cwd=tmp_path)
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert err.strip() == "swerve simulate: interrupted, nothing written"
    assert names(tmp_path) == []


def test_a_baselines_traces_hold_the_signals_it_has(tmp_path):
    done = swerve(
        "simulate", "--variant", "diffik", "--duration", "0.5", "--traces", "t.csv", cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    header = (tmp_path / "t.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],theta1 [rad]") and "q_cmd1 [rad]" in header
    assert "phi [rad]" not in header  # a baseline builds no psi
