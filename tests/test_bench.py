"""`swerve bench` on Dask: the problems are the generator's (one cylinder,
its region fitted, a reference across S1), the table is complete and the same
for the same seed, and a worker killed mid-run loses no result."""

import csv
import os
import signal

import pytest
from cli_runner import swerve

from swerve.analysis.bench import COLUMNS, problems, run_bench, wilson
from swerve.analysis.bench_cluster import make_client
from swerve.diagrams.scenario_file import scenario_from_dict

METHODS = ("full", "governed")
TIMING = {"us_per_evaluation", "wall_s", "controller_median_us", "controller_p99_us"}


@pytest.fixture(scope="module")
def drawn():
    return problems(3, seed=1)


def _figures(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def test_the_generator_draws_one_cylinder_problems_across_s1(drawn):
    from swerve.systems import fit

    assert problems(3, seed=1) == drawn  # deterministic
    for data in drawn:
        scenario = scenario_from_dict(data)
        assert len(scenario.obstacles) == 1 and len(scenario.regions) == 1
        region = scenario.regions[0]
        start, goal = scenario.theta_initial(), scenario.reference.waypoints[-1]
        assert not fit.inside(region, [start, goal], wrapped=False, scale=region.k).any()
        w = scenario.reference.waypoints
        segment = [
            tuple(a + u * (b - a) for a, b in zip(w[1], w[2], strict=True))
            for u in [i / 400 for i in range(401)]
        ]
        assert fit.inside(region, segment, wrapped=False).any()


def test_a_killed_worker_loses_no_result(drawn):
    client, cluster = make_client(workers=2)
    try:
        assert problems(3, seed=1, client=client) == drawn  # drawn on the cluster alike
        calm = run_bench(drawn, METHODS, client)
        pids = client.run(os.getpid)

        def kill_one(futures):
            os.kill(next(iter(pids.values())), signal.SIGKILL)

        rows = run_bench(drawn, METHODS, client, on_submitted=kill_one)
        after = client.run(os.getpid)
    finally:
        client.close()
        cluster.close()
    assert set(after.values()) != set(pids.values())  # the killed worker was replaced
    assert len(rows) == len(drawn) * len(METHODS)
    assert _figures(rows) == _figures(calm)


def test_bench_writes_a_complete_table_the_same_for_the_same_seed(tmp_path):
    tables = []
    for name in ("a", "b"):
        done = swerve(
            "bench",
            "--problems",
            "2",
            "--seed",
            "1",
            "--methods",
            *METHODS,
            "--workers",
            "1",
            "--out",
            name,
            cwd=tmp_path,
        )
        assert done.returncode == 0, done.stderr
        assert "success (95 % interval)" in done.stdout
        files = sorted(p.name for p in (tmp_path / name).iterdir() if p.name[0] != ".")
        assert files == [
            "bench.csv",
            "bench.png",
            "problem-000.toml",
            "problem-001.toml",
            "refusals.csv",
            "summary.csv",
            "summary.md",
        ]
        with open(tmp_path / name / "bench.csv") as f:
            rows = list(csv.DictReader(f))
        assert list(rows[0]) == list(COLUMNS) and len(rows) == 2 * len(METHODS)
        tables.append(_figures(rows))
    assert tables[0] == tables[1]  # the same seed, the same table (timing aside)
    rerun = swerve("simulate", "--scenario", "a/problem-000.toml", "--json", cwd=tmp_path)
    assert rerun.returncode in (0, 3), rerun.stderr


def test_the_success_interval():
    low, high = wilson(9, 10)
    assert 0.59 < low < 0.6 and 0.98 < high < 0.99
    assert wilson(0, 5)[0] == 0.0 and wilson(5, 5)[1] == 1.0


def _row(method, success):
    return dict.fromkeys(COLUMNS) | {
        "problem": 0,
        "method": method,
        "success": success,
        "collided": False,
        "min_clearance_m": 0.01,
        "peak_over_vmax": 0.9,
        "settle_time_s": 3.0,
        "us_per_evaluation": 100.0,
    }


def test_the_figure_takes_success_rates_of_0_and_1(tmp_path):
    """Wilson's interval ends round to the rate itself at 0 and 1 (found on a
    60-problem bench, where a negative error bar lost the report)."""
    from swerve.analysis.bench import bench_figure

    rows = [_row("none", False)] * 7 + [_row("governed", True)] * 7
    assert bench_figure(tmp_path / "b.png", rows).stat().st_size > 1000


def test_the_runs_are_kept_when_the_report_fails(tmp_path, monkeypatch):
    from swerve.commands.failed_runs import save_bench_rows

    monkeypatch.chdir(tmp_path)
    saved = save_bench_rows([_row("full", True), _row("governed", False)])
    with open(saved) as f:
        rows = list(csv.DictReader(f))
    assert saved.parent.resolve() == (tmp_path / "results" / "failed").resolve()
    assert [r["method"] for r in rows] == ["full", "governed"]


def test_parallel_efficiency_is_the_workers_busy_share():
    from swerve.analysis.bench import parallel_efficiency

    rows = [{"wall_s": 3.0}, {"wall_s": 1.0}, {"wall_s": None}]
    assert parallel_efficiency(rows, workers=2, wall_s=2.5) == 0.8


def test_a_median_of_the_runs_that_got_there_says_how_many_did():
    from swerve.analysis.bench import _of_runs

    assert _of_runs(2.5, 50, 50) == "2.50"
    assert _of_runs(2.5, 18, 50) == "2.50 (18 of 50)"
    assert _of_runs(float("nan"), 0, 50) == "none of 50"
