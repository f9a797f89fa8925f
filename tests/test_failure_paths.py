"""The failure-path promises, driven through the real command line:

1. a failed run never shows a traceback and always keeps its traces;
2. every input is checked against its bound (systems/checks.BOUNDS) first;
3. a command's wall time is bounded, post-processing included;
4. every file is written whole or not at all, signals included;
5. nothing is replaced without --force, and --force replaces only Swerve's own output;
6. output locations are checked before the run;
7. every documented format works or is refused up front;
8. the summary tells the truth (the reference's clearance, entered_s1).
"""

import json
import os
import signal
import subprocess
import time
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from cli_runner import command, swerve

from swerve.diagrams import PAPER, SimulationError, simulate
from swerve.diagrams.summary import Summary
from swerve.systems.checks import ScenarioError, bounds_markdown

REPO = Path(__file__).resolve().parents[1]
PAPER_TOML = (REPO / "scenarios" / "paper.toml").read_text()
FAILING = PAPER_TOML.replace("model_scale = 1.0", "model_scale = 0.05")


def start(*args, cwd):
    return subprocess.Popen(
        command() + list(args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
    )


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def no_traceback(done) -> bool:
    return "Traceback" not in done.stderr and "Traceback" not in done.stdout


# 1. A failed run: no traceback, traces kept, whatever the command.


def test_paper_with_a_failing_run_keeps_its_traces_and_writes_no_report(tmp_path):
    (tmp_path / "s.toml").write_text(FAILING)
    done = swerve("paper", "--scenario", "s.toml", "--out", "rep", "--no-animation", cwd=tmp_path)
    assert done.returncode == 1, done.stderr
    assert no_traceback(done)
    assert "deep inside S1" in done.stderr and "nothing written to rep" in done.stderr
    (saved,) = (tmp_path / "results" / "failed").iterdir()
    assert saved.read_text().startswith("t [s],")
    assert names(tmp_path) == ["results", "s.toml"]  # no report, no temporaries, no lock


def test_limits_cases_that_fail_keep_their_traces(tmp_path):
    from swerve.analysis.limits import CASES, run_limits

    failed = []
    rows = run_limits(
        [c for c in CASES if c.name == "torque saturation 25 N m"],
        on_failure=lambda case, result: failed.append((case.name, len(result.traces["t"]))),
    )
    assert rows[0]["summary"].failure
    assert failed and failed[0][1] > 10


def test_a_failure_inside_initialize_is_a_simulation_error_with_its_traces():
    from swerve.systems import control

    def broken(*args):
        raise RuntimeError("the controller broke")

    # Initialize publishes the per-step loggers, which evaluate the torque.
    with mock.patch.object(control, "linearized_acceleration", broken):
        with pytest.raises(SimulationError, match="the controller broke") as caught:
            simulate(PAPER.replace(duration=0.5))
    assert "stopped at t = 0.0000 s" in str(caught.value)  # before any step: in Initialize
    assert caught.value.result.summary.failure == str(caught.value)
    assert len(caught.value.result.traces["t"]) == 0
    assert caught.value.result.summary.max_joint_rate is None


def test_a_failure_in_post_processing_is_a_simulation_error_with_its_traces():
    from swerve.diagrams import run

    with mock.patch.object(run, "summarize", side_effect=ValueError("summary broke")):
        with pytest.raises(SimulationError, match="post-processing failed: summary broke") as c:
            simulate(PAPER.replace(duration=0.5))
    assert len(c.value.result.traces["t"]) > 10
    assert json.dumps(c.value.result.summary.as_dict(), allow_nan=False)  # valid JSON: no NaN


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"log_period": -1}, "log_period"),
        ({"log_period": 1e-9}, "log_period"),
        ({"accuracy": 0.0}, "accuracy"),
        ({"accuracy": float("nan")}, "accuracy"),
        ({"max_step": 1e9}, "max_step"),
        ({"max_wall_s": -1.0}, "max_wall_s"),
        ({"integrator": "rk99"}, "integrator"),
        ({"duration": 1e9}, "duration"),
        ({"duration": 10**400}, "duration"),
    ],
)
def test_api_arguments_are_checked_before_anything_runs(kwargs, key):
    with pytest.raises(ScenarioError) as caught:
        simulate(PAPER, **kwargs)
    assert caught.value.key == key


def test_a_diverging_run_is_reported_as_failed(tmp_path):
    text = PAPER_TOML.replace("model_scale = 1.0", "model_scale = 100.0")
    (tmp_path / "s.toml").write_text(text)
    done = swerve("simulate", "--scenario", "s.toml", "--duration", "3", "--json", cwd=tmp_path)
    assert done.returncode == 1 and no_traceback(done)
    summary = Summary(**json.loads(done.stdout))
    assert "joint rates diverged" in summary.failure
    assert max(summary.max_joint_rate) > 1000.0


# 2. Every input is checked against its bound, with a message.

HOSTILE = [
    # (what, old text, new text, words the message must hold)
    ("huge rate", "theta_dot = [0.0, 0.0]", "theta_dot = [1e300, 0]", ["initial.theta_dot", "100"]),
    ("huge k", "k = 2.0", "k = 1e300", ["region.k", "<= 10"]),
    ("huge a", "a = 1.78", "a = 4.0", ["region.a", "wraps"]),
    ("400 digits", "duration = 6.0", "duration = 1" + "0" * 400, ["duration", "too large"]),
    ("long run", "duration = 6.0", "duration = 1e9", ["duration", "<= 600"]),
    ("huge radius", "radius = 0.09", "radius = 1e15", ["obstacle.radius", "<= 10"]),
    ("segfault radius", "radius = 0.09", "radius = 1e10", ["obstacle.radius", "<= 10"]),
    ("far obstacle", "center = [0.0, 0.70]", "center = [1e9, 0.7]", ["obstacle.center", "100"]),
    ("fast vmax", "vmax = 5.0", "vmax = 1e9", ["control.vmax", "<= 1000"]),
    ("table for a number", "duration = 6.0", "duration = { a = 1 }", ["duration", "not a table"]),
    ("number for a table", "[arm]", "arm = 5\n[arm2]", ["arm = 5", "must be a table"]),
    ("huge gain", "kp = 200.0", "kp = 1e12", ["control.kp", "<= 1e+06"]),
    ("period as long as the run", "model_scale = 1.0", "period = 6.0", ["shorter than the run"]),
    ("tiny period", "model_scale = 1.0", "period = 1e-9", ["control.period", ">= 1e-05"]),
    ("huge waypoint", "[3.14, 0.4]]", "[3.14e30, 0.4]]", ["reference.waypoints[2]", "100"]),
    ("huge time", "times = [0.0, 1.0, 4.0]", "times = [0.0, 1.0, 4e9]", ["reference.times[2]"]),
]


@pytest.mark.parametrize("what, old, new, words", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_values_are_refused_with_exit_2_and_nothing_written(
    tmp_path, what, old, new, words
):
    assert old in PAPER_TOML, old
    (tmp_path / "s.toml").write_text(PAPER_TOML.replace(old, new, 1))
    done = swerve("simulate", "--scenario", "s.toml", "--traces", "t.csv", cwd=tmp_path, timeout=60)
    assert done.returncode == 2, (what, done.stderr)
    assert no_traceback(done)
    for word in words:
        assert word in done.stderr, (what, done.stderr)
    assert names(tmp_path) == ["s.toml"]


@pytest.mark.parametrize(
    "content, words",
    [
        (bytes(range(256)) * 4, "not UTF-8 text"),
        ("vmax = 'caf\u00e9'".encode("latin-1"), "not UTF-8 text"),
        (b"duration = 6.0\x00\n", "NUL"),
    ],
    ids=["binary", "latin-1", "nul"],
)
def test_files_that_are_not_utf8_text(tmp_path, content, words):
    (tmp_path / "s.toml").write_bytes(content)
    done = swerve("simulate", "--scenario", "s.toml", cwd=tmp_path)
    assert done.returncode == 2 and no_traceback(done)
    assert words in done.stderr


def test_docs_list_every_bound():
    assert bounds_markdown() in (REPO / "docs" / "scenario.md").read_text()


# 3. The whole command's wall time is bounded.


def complete_traces(path: Path) -> int:
    """Asserts that a traces CSV is whole: its header of named columns, then
    rows of as many numbers, in time order; returns its number of rows."""
    header, *rows = path.read_text().splitlines()
    columns = header.split(",")
    assert columns[0] == "t [s]" and len(columns) > 5, header
    data = np.array([[float(x) for x in row.split(",")] for row in rows])
    assert data.shape == (len(rows), len(columns)) and len(rows) > 1, (path, data.shape)
    assert np.all(np.diff(data[:, 0]) >= 0) and np.isfinite(data[:, 0]).all()
    return len(rows)


def test_the_command_budget_stops_a_long_run_and_keeps_its_traces(tmp_path):
    # 600 s with a 1 ms digital controller is minutes of wall time on any
    # machine, and the run starts well inside the 6 s: the budget always ends
    # it in the run, which stops as failed and keeps its traces.
    done = swerve(
        "simulate",
        "--duration",
        "600",
        "--control-period",
        "0.001",
        "--max-wall-s",
        "6",
        "--json",
        cwd=tmp_path,
        timeout=120,
    )
    assert done.returncode == 1 and no_traceback(done), done.stderr
    summary = Summary(**json.loads(done.stdout))
    assert summary.failure and summary.duration_s is None  # the run's, not a finished one
    (saved,) = (tmp_path / "results" / "failed").iterdir()
    assert complete_traces(saved) > 10
    assert names(tmp_path) == ["results"]


def test_the_command_budget_bounds_paper(tmp_path):
    # Wherever the budget runs out (in a run, or drawing), the command stops.
    done = swerve("paper", "--out", "rep", "--max-wall-s", "2", cwd=tmp_path, timeout=120)
    assert done.returncode == 1 and no_traceback(done)
    assert "wall time" in done.stderr or "wall-time budget" in done.stderr, done.stderr
    assert "nothing written" in done.stderr
    assert not (tmp_path / "rep").exists()
    assert [n for n in names(tmp_path) if n.startswith(".")] == []


def test_the_command_budget_bounds_post_processing(tmp_path, paper_runs):
    from swerve.analysis import report
    from swerve.diagrams.budget import WallTimeExceeded, wall_budget

    def slow(*args, **kwargs):
        time.sleep(30)

    # The runs are the session's, at once: on a loaded machine the runs
    # themselves could use up the budget (a run stopped by it fails instead),
    # so the budget ends in the post-processing, which takes 30 s, wherever.
    t0 = time.perf_counter()
    with (
        mock.patch.object(report, "_run_variants", lambda scenario, progress: dict(paper_runs)),
        mock.patch.object(report, "measure_joint_space_obstacle", slow),
    ):
        with pytest.raises(WallTimeExceeded), wall_budget(3.0):
            report.write_paper_report(tmp_path / "rep", animation=False, progress=lambda _: None)
    assert time.perf_counter() - t0 < 25
    assert names(tmp_path) == []


# 4. Whole or nothing, signals included.


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_simulate_leaves_nothing(tmp_path, sig, code):
    process = start("simulate", "--duration", "600", "--traces", "t.csv", cwd=tmp_path)
    time.sleep(3.0)
    process.send_signal(sig)
    out, err = process.communicate(timeout=60)
    assert process.returncode == code, err
    assert "Traceback" not in err
    assert err.strip().endswith("nothing written")
    assert names(tmp_path) == []


def test_sigterm_during_paper_leaves_no_partial_folder(tmp_path):
    process = start("paper", "--out", "rep", cwd=tmp_path)
    deadline = time.time() + 60
    while time.time() < deadline and not any(
        n.startswith(".rep.swerve-tmp") for n in os.listdir(tmp_path)
    ):
        time.sleep(0.05)
    time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143 and "Traceback" not in err
    assert "terminated, nothing written" in err
    assert names(tmp_path) == []


def test_stale_temporaries_and_locks_of_dead_runs_are_removed(tmp_path):
    dead = 2**22 + 12345  # above the default pid_max: never a live process
    (tmp_path / f".rep.swerve-tmp.{dead}").mkdir()
    (tmp_path / f".rep.swerve-tmp.{dead}" / "fig.png").write_text("half")
    (tmp_path / ".rep.swerve-lock").write_text(str(dead))
    done = swerve("paper", "--out", "rep", "--no-animation", "--duration", "1", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert names(tmp_path) == ["rep"]


@pytest.fixture
def tiny_filesystem(tmp_path):
    """A 64 KiB tmpfs (needs mount rights; skipped with the reason otherwise)."""
    mount = tmp_path / "tiny"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small filesystem here: {done.stderr.decode().strip()}")
    yield mount
    subprocess.run(["umount", str(mount)], capture_output=True)


def test_a_full_disk_leaves_no_truncated_file(tiny_filesystem, tmp_path):
    target = str(tiny_filesystem / "t.csv")  # about 250 kB of traces
    done = swerve("simulate", "--duration", "30", "--traces", target, cwd=tmp_path)
    assert done.returncode == 1 and no_traceback(done)
    assert "No space left on device" in done.stderr and "nothing written" in done.stderr
    assert os.listdir(tiny_filesystem) == []


# 5. No overwrite without --force; --force replaces only Swerve's own output.


def test_two_papers_into_one_folder_the_second_refuses(tmp_path):
    first = start("paper", "--out", "rep", "--no-animation", cwd=tmp_path)
    deadline = time.time() + 60
    while time.time() < deadline and not (tmp_path / ".rep.swerve-lock").exists():
        time.sleep(0.05)
    second = swerve("paper", "--out", "rep", "--no-animation", cwd=tmp_path)
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert second.returncode == 2 and "another swerve" in second.stderr
    assert names(tmp_path) == ["rep"]


def test_failed_trace_names_never_collide(tmp_path):
    (tmp_path / "s.toml").write_text(FAILING)
    runs = [start("simulate", "--scenario", "s.toml", cwd=tmp_path) for _ in range(2)]
    for run in runs:
        run.communicate(timeout=300)
        assert run.returncode == 1
    saved = list((tmp_path / "results" / "failed").iterdir())
    assert len(saved) == 2


def test_unique_file_takes_a_free_name(tmp_path):
    from swerve.analysis.output import unique_file

    paths = [unique_file(tmp_path, "x", ".csv", lambda p: p.write_text("t [s],a\n")) for _ in "ab"]
    assert [p.name for p in paths] == ["x.csv", "x-2.csv"]


@pytest.mark.parametrize("where", ["cwd", "scenario parent", "symlink", "foreign file"])
def test_force_never_destroys_what_is_not_swerves(tmp_path, where):
    (tmp_path / "s.toml").write_text(PAPER_TOML)
    if where == "cwd":
        args, cwd = ["paper", "--out", ".", "--force"], tmp_path
        words = "the current folder"
    elif where == "scenario parent":
        inner = tmp_path / "inputs"
        inner.mkdir()
        (inner / "s.toml").write_text(PAPER_TOML)
        args = ["paper", "--scenario", "inputs/s.toml", "--out", "inputs", "--force"]
        cwd, words = tmp_path, "an input of this run"
    elif where == "symlink":
        (tmp_path / "real").mkdir()
        (tmp_path / "link").symlink_to(tmp_path / "real")
        args, cwd, words = ["paper", "--out", "link", "--force"], tmp_path, "symbolic link"
    else:
        (tmp_path / "notes.csv").write_text("my,own,data\n")
        args = ["simulate", "--traces", "notes.csv", "--force"]
        cwd, words = tmp_path, "not a file Swerve wrote"
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    done = swerve(*args, "--no-animation" if args[0] == "paper" else "--json", cwd=cwd)
    assert done.returncode == 2 and no_traceback(done)
    assert words in done.stderr, done.stderr
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before


def test_force_replaces_swerves_own_traces(tmp_path):
    assert (
        swerve("simulate", "--duration", "0.5", "--traces", "t.csv", cwd=tmp_path).returncode == 0
    )
    first = (tmp_path / "t.csv").read_text()
    done = swerve("simulate", "--duration", "1", "--traces", "t.csv", "--force", cwd=tmp_path)
    assert done.returncode == 0 and (tmp_path / "t.csv").read_text() != first
    assert names(tmp_path) == ["t.csv"]


# 6. Output locations are checked before the run.


@pytest.fixture
def read_only_folder(tmp_path):
    """A folder that refuses writes even to root: a read-only tmpfs, or a
    chmod 555 folder for other users (skipped with the reason otherwise)."""
    folder = tmp_path / "ro"
    folder.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(folder)], capture_output=True
    )
    if done.returncode == 0:
        yield folder
        subprocess.run(["umount", str(folder)], capture_output=True)
        return
    if os.geteuid() == 0:
        pytest.skip("root ignores permissions and cannot mount here: no read-only folder")
    folder.chmod(0o555)
    yield folder
    folder.chmod(0o755)


@pytest.mark.parametrize("command", ["simulate", "paper", "graph"])
def test_a_read_only_folder_is_refused_before_the_run(read_only_folder, tmp_path, command):
    target = {
        "simulate": ["simulate", "--traces", str(read_only_folder / "t.csv")],
        "paper": ["paper", "--out", str(read_only_folder / "rep")],
        "graph": ["graph", "--out", str(read_only_folder / "g.svg")],
    }[command]
    t0 = time.perf_counter()
    done = swerve(*target, cwd=tmp_path)
    assert done.returncode == 2 and no_traceback(done)
    assert "cannot write in folder" in done.stderr
    assert "simulated" not in done.stderr  # refused before any run
    assert time.perf_counter() - t0 < 30
    assert os.listdir(read_only_folder) == []


@pytest.mark.parametrize(
    "args, words",
    [
        (["simulate", "--traces", ""], "an empty path"),
        (["simulate", "--traces", "afile/t.csv"], "is a file, not a folder"),
        (["simulate", "--traces", "dir.csv"], "is a folder; give a file name"),
        (["simulate", "--traces", "nowhere/t.csv"], "no folder nowhere"),
        (["paper", "--out", ""], "an empty path"),
        (["paper", "--out", "afile"], "exists and is not a folder"),
        (["paper", "--out", "afile/rep"], "is a file, not a folder"),
        (["graph", "--out", "afile/g.svg"], "is a file, not a folder"),
        (["graph", "--out", "dir.csv/g.svg"], "cannot write in folder dir.csv"),
        (["simulate", "--scenario", ""], "an empty path"),
        (["simulate", "--scenario", "dir.csv"], "is a folder, not a scenario file"),
    ],
)
def test_bad_output_locations_are_refused_up_front(tmp_path, args, words):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "dir.csv").mkdir()
    if "dir.csv/g.svg" in args:
        (tmp_path / "dir.csv").chmod(0o555)
        if os.geteuid() == 0:
            pytest.skip("root ignores folder permissions")
    done = swerve(*args, cwd=tmp_path)
    assert done.returncode == 2 and no_traceback(done), done.stderr
    assert words in done.stderr, done.stderr
    assert names(tmp_path) == ["afile", "dir.csv"]


# 7. Every documented format works or is refused up front.


def test_graph_pdf_works_without_a_system_dot(tmp_path):
    done = swerve("graph", "--out", "g.pdf", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "g.pdf").read_bytes().startswith(b"%PDF")


def test_a_huge_max_depth_is_refused(tmp_path):
    done = swerve("graph", "--out", "g.svg", "--max-depth", "9" * 30, cwd=tmp_path)
    assert done.returncode == 2 and "--max-depth" in done.stderr and no_traceback(done)
    assert names(tmp_path) == []


# 8. The summary tells the truth.


def test_a_collision_shorter_than_a_millisecond_is_not_missed():
    from swerve.diagrams import make_swerve_diagram
    from swerve.diagrams.run_figures import reference_min_clearance
    from swerve.diagrams.swerve_diagram import clearance_along

    # Across the obstacle in 0.4 ms: a 1 ms grid poses the arm only before and after.
    scenario = PAPER.replace(
        **{
            "reference.times": (0.0, 0.0006, 0.001, 1.0),
            "reference.waypoints": ((0.0, 0.4), (0.0, 0.4), (3.14, 0.4), (3.14, 0.4)),
        }
    )
    swerve_diagram = make_swerve_diagram(scenario)
    path = scenario.path()
    dense = clearance_along(swerve_diagram, [path.value(t) for t in np.linspace(0, 0.0011, 20001)])
    measured = reference_min_clearance(swerve_diagram, 1.0)
    assert dense.min() < -0.1
    assert measured == pytest.approx(dense.min(), abs=1e-4)
    assert measured <= dense.min() + 1e-6


def test_entered_s1_agrees_with_a_stop_deep_inside_s1(tmp_path):
    (tmp_path / "s.toml").write_text(FAILING)
    done = swerve("simulate", "--scenario", "s.toml", "--json", cwd=tmp_path)
    summary = Summary(**json.loads(done.stdout))
    assert "deep inside S1" in summary.failure
    stated = float(summary.failure.split("r / mu = ")[1].split(";")[0])
    assert summary.entered_s1 is True
    assert summary.min_r_over_mu <= stated + 5e-4
