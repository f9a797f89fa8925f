"""The installed package imports from anywhere: the repository root (where the
source folders sit beside the installed copy), a folder of its own, and through
``python -m`` entry points. CI runs this from a normal (non-editable) install."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _python(*args, cwd, timeout=300):
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout
    )


IMPORTS = (
    "import swerve, swerve.cli, swerve.systems, swerve.diagrams, swerve.analysis, swerve.urdf; "
    "from swerve.diagrams import PAPER, simulate; print(swerve.diagrams.__file__)"
)


@pytest.mark.parametrize("where", ["root", "elsewhere"])
def test_every_subpackage_imports(tmp_path, where):
    done = _python("-c", IMPORTS, cwd=REPO if where == "root" else tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("__init__.py")


def test_python_m_benchmarks_runs_from_the_root():
    done = _python("-m", "benchmarks", "--help", cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert "usage" in done.stdout


def test_python_m_pytest_collects_from_the_root():
    # -n 0: collecting needs no xdist workers (the suite's addopts start them).
    done = _python(
        "-m", "pytest", "--collect-only", "-q", "-n", "0", "tests/test_region.py", cwd=REPO
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_readme_python_example_runs_from_the_root():
    readme = (REPO / "README.md").read_text()
    (example,) = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    done = _python("-c", example, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("\n") >= 3


def test_the_benchmark_drives_every_block():
    """The benchmark's per-block timings feed each block its real port sizes."""
    code = (
        "from benchmarks.__main__ import measure_controller; "
        "r = measure_controller(20); print(sorted(r['blocks_us']))"
    )
    done = _python("-c", code, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert "linearizing_torque" in done.stdout and "feedback_time_scaling" in done.stdout


def _benchmark_json(imports: str, expression: str):
    """``expression`` after ``imports``, evaluated from the repository root
    (where the benchmarks folder imports) by the installed Python, through JSON."""
    done = _python("-c", f"import json; {imports}; print(json.dumps({expression}))", cwd=REPO)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_the_scipy_peer_agrees_with_swerve():
    """The benchmark's NumPy/SciPy peer of the full variant gives Swerve's
    summary of the same run, within the benchmark's tolerances."""
    rows = _benchmark_json(
        "from benchmarks.scipy_peer import peer_run; from benchmarks.__main__ import compare; "
        "from swerve.diagrams import simulate",
        "compare(peer_run(), simulate().summary.as_dict())",
    )
    assert len(rows) == 5
    for key, row in rows.items():
        assert row["within"], (key, row)


def test_the_findings_behind_the_performance_section():
    """`python -m benchmarks.findings`' deterministic claims: a per-step
    logger of a controller output costs one more controller evaluation per
    step (Drake invalidates the cache at each step's start); FCL's
    capsule-cylinder distance errs where Swerve's sphere does not; the CBF's
    d'' is exact where the fixed point's is off, mostly too high."""
    calls, errors, second = _benchmark_json(
        "from benchmarks.findings import cbf_second_derivative, fcl_cylinder_errors,"
        " logger_reevaluations",
        "[logger_reevaluations(), fcl_cylinder_errors(poses=300), cbf_second_derivative(100)]",
    )
    quiet, logged = (
        calls["one block, torque logged: False"],
        calls["one block, torque logged: True"],
    )
    assert quiet["controller_calls"] == quiet["derivative_evaluations"]
    assert logged["controller_calls"] > 1.2 * logged["derivative_evaluations"]
    digital = calls["full, digital 1 ms, loggers: True"]
    assert digital["controller_calls"] == digital["derivative_evaluations"] // 3 == 6000
    assert errors["sphere (Swerve)"]["max_error_m"] < 1e-12
    assert errors["cylinder (FCL's GJK)"]["max_error_m"] > 1e-4
    assert second["exact: median, largest error (m/s^2)"][1] < 1e-3
    assert second["fixed point: median, largest error (m/s^2)"][0] > 0.5
    assert second["fixed point: share too high (unsafe)"] > 0.5
