"""The ``swerve`` command line, run as a user would: in this process
(tests/cli_runner.py), and the installed command in a process of its own for
its exit codes."""

import json

import pytest
from cli_runner import swerve, swerve_process

from swerve.diagrams.summary import Summary

KEYS = {
    "variant",
    "max_joint_rate",
    "min_clearance_m",
    "reference_min_clearance_m",
    "collided",
    "settle_time_s",
    "final_error_rad",
    "sim_wall_s",
}


@pytest.mark.parametrize("variant", ["full", "none"])
def test_simulate_json(variant):
    done = swerve("simulate", "--variant", variant, "--duration", "1.5", "--json")
    assert done.returncode == 0, done.stderr
    summary = Summary(**json.loads(done.stdout))
    assert KEYS <= summary.as_dict().keys()
    assert summary.variant == variant
    assert len(summary.max_joint_rate) == 2
    assert summary.duration_s == pytest.approx(1.5)
    assert isinstance(summary.collided, bool)


def test_simulate_digital_controller():
    done = swerve("simulate", "--control-period", "0.005", "--duration", "1", "--json")
    assert done.returncode == 0, done.stderr
    summary = Summary(**json.loads(done.stdout))
    assert summary.control_period_s == 0.005
    assert summary.controller.startswith("digital")


def test_simulate_table():
    done = swerve("simulate", "--duration", "0.5", "--vmax", "4", "--gamma", "8", "4")
    assert done.returncode == 0, done.stderr
    assert "peak joint rate (rad/s)" in done.stdout
    assert "V_max (rad/s)                  4" in done.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["--vmax", "0"], "--vmax: 0: must be a number >= 0.001 and <= 1000 (rad/s)"),
        (["--vmax", "1e9"], "--vmax: 1e9: must be a number >= 0.001 and <= 1000 (rad/s)"),
        (["--vmax", "nan"], "--vmax: nan: must be a finite number"),
        (["--gamma", "1", "-2"], "--gamma: -2: must be a number >= 0"),
        (["--duration", "abc"], "--duration: expected a number"),
        (["--duration", "1e9"], "--duration: 1e9: must be a number > 0 and <= 600 (s)"),
        (["--variant", "fast"], "invalid choice: 'fast'"),
        (["--control-period", "-0.001"], "--control-period: -0.001: must be a number >= 1e-05"),
        (["--control-period", "0.5", "--duration", "0.5"], "control.period = 0.5: must be shorter"),
        (["--max-wall-s", "0"], "--max-wall-s: 0: must be a number > 0"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(args, message):
    done = swerve("simulate", *args)
    assert done.returncode == 2
    assert message in done.stderr
    assert done.stdout == ""


def test_help_explains_every_option():
    done = swerve("simulate", "--help")
    assert done.returncode == 0
    for option in ("--variant", "--vmax", "--gamma", "--duration", "--json"):
        assert option in done.stdout


def test_a_run_over_vmax_warns_and_check_makes_it_exit_3(tmp_path):
    done = swerve("simulate", "--variant", "none", "--json")
    assert done.returncode == 0
    assert "warning: a joint rate exceeded V_max = 5 rad/s: peak 5.722" in done.stderr
    done = swerve("simulate", "--variant", "none", "--check", "--json")
    assert done.returncode == 3 and json.loads(done.stdout)["rate_violation"] > 0
    done = swerve("simulate", "--variant", "full", "--check")
    assert done.returncode == 0 and "warning" not in done.stderr


def test_a_colliding_run_warns(tmp_path):
    # The controller's model 20 % heavy carries the arm into the obstacle (Limits).
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml").read_text()
    (tmp_path / "s.toml").write_text(text.replace("model_scale = 1.0", "model_scale = 1.2"))
    done = swerve("simulate", "--scenario", str(tmp_path / "s.toml"), "--check")
    assert done.returncode == 3
    assert "warning: the arm collided with the obstacle: clearance -0.05" in done.stderr


def test_the_installed_command_exits_0_2_and_3_with_its_words():
    """The installed entry point (swerve.entry:main), in a process of its own,
    as the in-process runs' swerve.cli.main: its help, a refused option, and a
    run that --check fails; each says what the in-process runs say."""
    done = swerve_process("simulate", "--help")
    assert done.returncode == 0 and "--vmax" in done.stdout
    done = swerve_process("simulate", "--vmax", "0")
    assert done.returncode == 2 and done.stdout == ""
    assert "--vmax: 0: must be a number >= 0.001 and <= 1000 (rad/s)" in done.stderr
    done = swerve_process("simulate", "--variant", "none", "--check", "--json")
    assert done.returncode == 3 and json.loads(done.stdout)["rate_violation"] > 0
    assert "warning: a joint rate exceeded V_max = 5 rad/s: peak 5.722" in done.stderr
    assert done.stderr == swerve("simulate", "--variant", "none", "--check", "--json").stderr


def _global_state(names):
    """What a command run in process could leave changed behind it."""
    import os
    import signal
    import sys
    import warnings

    return (
        {n: signal.getsignal(getattr(signal, n)) for n in names},
        dict(os.environ),
        list(warnings.filters),
        os.getcwd(),
        sys.stdout,
        sys.stderr,
    )


def test_an_in_process_run_leaves_the_process_as_it_was(tmp_path):
    """What swerve.cli.main changes of the process while it runs (signal
    handlers, the interval timer, MPLCONFIGDIR, warnings filters, the working
    folder) is put back by the in-process runner, so no run leaks into the
    tests after it."""
    import signal

    names = [n for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGALRM") if hasattr(signal, n)]
    before = _global_state(names)
    done = swerve("simulate", "--duration", "0.5", "--traces", "t.csv", cwd=tmp_path)
    assert done.returncode == 0 and (tmp_path / "t.csv").exists()
    after = _global_state(names)
    assert after == before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
