"""``swerve bench``: every method on every random problem, on Dask.

Problems (seeded, deterministic): single-cylinder scenes of analysis.scenes
(``random_scene(i, seed, counts=(1,))``): a cylinder whose joint-space image is
one bounded component, its region fitted from the geometry, a reference between
start and goal outside S2 that crosses S1, V_max and the reference's speed drawn
from analysis.scenes' stated ranges. Each problem is a plain dict (a scenario
file's content) and is written as ``problem-NNN.toml``, so any one reruns with
``swerve simulate --scenario``.

Each task ships one (problem, method) pair to a Dask worker, which builds the
diagram there (pydrake Diagrams do not pickle) and returns one row of plain
numbers. The default cluster is a ``dask.distributed.LocalCluster`` of P worker
processes with one thread each; ``scheduler`` joins an existing cluster. A
worker that dies loses no result: the scheduler runs its tasks again elsewhere
(up to TASK_RETRIES more times), and the table is complete or the bench fails.
"""

from __future__ import annotations

import csv
import logging
import math
import time
from pathlib import Path

import numpy as np

TASK_RETRIES = 3
"""How many more times a task runs when its worker dies under it."""

COLUMNS = (
    "problem",
    "method",
    "success",
    "collided",
    "min_clearance_m",
    "peak_over_vmax",
    "time_above_vmax_s",
    "settle_time_s",
    "final_error_rad",
    "path_length_rad",
    "peak_torque_nm",
    "us_per_evaluation",
    "wall_s",
    "vmax",
    "duration_s",
    "cbf_qp_relaxed",
    "cbf_qp_failed",
    "failure",
)
"""The per-run table's columns (bench.csv). cbf_qp_relaxed and cbf_qp_failed
are the CBF filter's programs relaxed and failed (its summary's counts; empty
for the other methods). us_per_evaluation is the run's
AdvanceTo wall time over its derivative evaluations (the whole diagram, plant
included), wall_s the whole task's (building the diagram, fitting the region,
simulating, summarising): both depend on the machine and its load, unlike every
other column."""


def draw_problem(index: int, seed: int, grid: int | None = None) -> dict | None:
    """Draw ``index`` of the stream ``seed``: a problem's scenario dict, or
    None where the draw finds no reference (deterministic per index)."""
    from swerve.analysis.scenes import SCENE_GRID, random_scene

    scene = random_scene(index, seed, counts=(1,), grid=SCENE_GRID if grid is None else grid)
    return scene.data


def problems(count: int, seed: int = 0, grid: int | None = None, client=None) -> list[dict]:
    """``count`` single-cylinder problems of the stream ``seed``, as scenario
    dicts: the first ``count`` draws that find a reference, in index order
    (deterministic). With a Dask ``client`` the draws run on its workers (each
    draw fits its cylinder's region, about 0.7 s here), ``count`` at a time
    and then as many more as were refused; the same problems either way."""
    out: list[dict] = []
    index = 0
    while len(out) < count:
        batch = range(index, index + count - len(out))
        if client is None:
            drawn = [draw_problem(i, seed, grid) for i in batch]
        else:
            futures = [
                client.submit(
                    draw_problem, i, seed, grid, key=f"draw-{seed}-{i}", retries=TASK_RETRIES
                )
                for i in batch
            ]
            drawn = client.gather(futures)
        index = batch.stop
        out += [data for data in drawn if data is not None]
    return out


def run_task(problem: int, data: dict, method: str) -> dict:
    """One run of one method on one problem, on whichever process runs it."""
    # Drake's INFO lines (a solver's status on a CBF-QP it does not solve)
    # would interleave with the progress bar; warnings still show.
    logging.getLogger("drake").setLevel(logging.WARNING)
    start = time.perf_counter()
    row = _run_row(problem, data, method)
    return row | {"wall_s": time.perf_counter() - start}


def _run_row(problem: int, data: dict, method: str) -> dict:
    """The row of one run. It succeeds as a scene's run does (analysis.scenes):
    no collision, within SETTLED of the goal by the end, peak rate within
    PEAK_MAX x V_max."""
    from swerve.analysis.scenes import PEAK_MAX, SETTLED
    from swerve.diagrams.run import SimulationError, simulate
    from swerve.diagrams.scenario_file import scenario_from_dict

    scenario = scenario_from_dict(data).replace(**{"control.variant": method})
    try:
        result = simulate(scenario)
    except SimulationError as err:
        result = err.result
    except Exception as err:  # a defect in one method must not cost the others' results
        return _failed_row(problem, method, scenario, f"{type(err).__name__}: {err}")
    s, traces = result.summary, result.traces
    theta = traces["theta"]
    finite = np.all(np.isfinite(theta), axis=1)
    path = float(np.abs(np.diff(theta[finite], axis=0)).max(axis=1).sum()) if finite.any() else None
    peak = max(s.max_joint_rate) / scenario.control.vmax if s.max_joint_rate else None
    error = s.final_error_rad
    evaluations = s.derivative_evaluations
    success = (
        not s.collided
        and s.failure is None
        and error is not None
        and error <= SETTLED
        and peak is not None
        and peak <= PEAK_MAX
    )
    return {
        "problem": problem,
        "method": method,
        "success": bool(success),
        "collided": bool(s.collided),
        "min_clearance_m": s.min_clearance_m,
        "peak_over_vmax": peak,
        "time_above_vmax_s": s.time_above_vmax_s,
        "settle_time_s": s.settle_time_s,
        "final_error_rad": error,
        "path_length_rad": path,
        "peak_torque_nm": max(s.peak_torque_nm) if s.peak_torque_nm else None,
        "us_per_evaluation": 1e6 * s.sim_wall_s / evaluations if evaluations else None,
        "vmax": scenario.control.vmax,
        "duration_s": scenario.duration,
        "cbf_qp_relaxed": s.cbf_qp_relaxed_evaluations,
        "cbf_qp_failed": s.cbf_qp_failed_evaluations,
        "failure": s.failure,
    }


def _failed_row(problem: int, method: str, scenario, message: str) -> dict:
    """The row of a run that raised (not a SimulationError): a failure."""
    return dict.fromkeys(COLUMNS) | {
        "problem": problem,
        "method": method,
        "success": False,
        "collided": False,
        "vmax": scenario.control.vmax,
        "duration_s": scenario.duration,
        "failure": message,
    }


def make_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: of an existing cluster at ``scheduler``, or of a new
    LocalCluster of ``workers`` processes (default: the cores), one thread
    each. Returns (client, cluster or None)."""
    import os

    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler), None
    cluster = LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def parallel_efficiency(rows, workers: int, wall_s: float) -> float:
    """The share of the workers' time spent running tasks: the runs' summed
    wall time over workers x the bench's. A speed-up from 1 to P workers of
    about P x this, measured in one run (timing two runs apart compares the
    machine's load as well)."""
    busy = sum(r["wall_s"] for r in rows if r.get("wall_s") is not None)
    return busy / (workers * wall_s) if wall_s > 0 else math.nan


def run_bench(
    problem_dicts: list[dict], methods, client, progress=None, on_submitted=None
) -> list[dict]:
    """Every method on every problem on ``client``'s cluster: one row per
    run, ordered by problem and method (whatever order they finish in)."""
    from dask.distributed import as_completed

    futures = [
        client.submit(run_task, i, data, method, key=f"run-{i}-{method}", retries=TASK_RETRIES)
        for i, data in enumerate(problem_dicts)
        for method in methods
    ]
    if on_submitted is not None:
        on_submitted(futures)
    rows, start = [], time.perf_counter()
    for done, future in enumerate(as_completed(futures), 1):
        rows.append(future.result())
        if progress is not None:
            progress(_bar(done, len(futures), time.perf_counter() - start))
    order = {m: k for k, m in enumerate(methods)}
    return sorted(rows, key=lambda r: (r["problem"], order[r["method"]]))


def _bar(done: int, total: int, seconds: float, width: int = 30) -> str:
    filled = int(width * done / total)
    eta = seconds / done * (total - done)
    bar = "#" * filled + "." * (width - filled)
    return f"[{bar}] {done}/{total} runs, {seconds:.0f} s, ~{eta:.0f} s left"


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarize_bench(rows) -> list[dict]:
    """Per method: runs, success rate with its 95 % interval, collisions, the
    median and worst of the figures."""
    out = []
    for method in dict.fromkeys(r["method"] for r in rows):
        sel = [r for r in rows if r["method"] == method]

        def values(key, sel=sel):
            return [r[key] for r in sel if r[key] is not None]

        successes = sum(r["success"] for r in sel)
        low, high = wilson(successes, len(sel))
        out.append(
            {
                "method": method,
                "runs": len(sel),
                "success_rate": successes / len(sel),
                "success_low": low,
                "success_high": high,
                "collisions": sum(r["collided"] for r in sel),
                "median_min_clearance_m": float(np.median(values("min_clearance_m"))),
                "worst_peak_over_vmax": max(values("peak_over_vmax"), default=math.nan),
                "median_settle_time_s": float(np.median(values("settle_time_s")))
                if values("settle_time_s")
                else math.nan,
                "median_us_per_evaluation": float(np.median(values("us_per_evaluation"))),
            }
        )
    return out


def bench_markdown(summary) -> str:
    lines = [
        "| method | runs | success (95 % interval) | collisions | median min clearance (mm) | "
        "worst peak / V_max | median settle time (s) | median us / evaluation |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['method']} | {s['runs']} | {100 * s['success_rate']:.1f} % "
            f"({100 * s['success_low']:.1f}-{100 * s['success_high']:.1f}) | {s['collisions']} | "
            f"{1000 * s['median_min_clearance_m']:.1f} | {s['worst_peak_over_vmax']:.3f} | "
            f"{s['median_settle_time_s']:.2f} | {s['median_us_per_evaluation']:.0f} |"
        )
    return "\n".join(lines)


def bench_figure(path: Path, rows) -> Path:
    """Success rate per method (with its interval) and the distributions of
    minimum clearance, peak rate / V_max and settle time."""
    from matplotlib.figure import Figure

    from swerve.analysis.plots import save_figure

    summary = summarize_bench(rows)
    methods = [s["method"] for s in summary]
    fig = Figure(figsize=(11, 8))
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    rates = [100 * s["success_rate"] for s in summary]
    errors = [  # clipped at 0: the interval's ends round to the rate itself at 0 and 1
        [max(0.0, 100 * (s["success_rate"] - s["success_low"])) for s in summary],
        [max(0.0, 100 * (s["success_high"] - s["success_rate"])) for s in summary],
    ]
    ax.bar(methods, rates, yerr=errors, capsize=4, color="tab:blue", alpha=0.8)
    ax.set(ylabel="success (%)", ylim=(0, 105), title="success rate, 95 % interval")
    for ax, key, label in (
        (axes[0, 1], "min_clearance_m", "minimum clearance (m)"),
        (axes[1, 0], "peak_over_vmax", "peak joint rate / V_max"),
        (axes[1, 1], "settle_time_s", "settle time (s)"),
    ):
        data = [[r[key] for r in rows if r["method"] == m and r[key] is not None] for m in methods]
        ax.boxplot([d if d else [math.nan] for d in data])
        ax.set_xticks(range(1, len(methods) + 1), methods)
        ax.set(title=label)
        ax.grid(alpha=0.3)
    axes[1, 0].axhline(1.0, color="k", lw=0.8)
    fig.suptitle(f"swerve bench: {len(rows) // max(1, len(methods))} problems")
    fig.tight_layout()
    return save_figure(fig, path)


def write_csv(path: Path, rows, fields=COLUMNS) -> None:
    """Rows (dicts) as CSV with the given columns, None as an empty cell."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields))
        writer.writeheader()
        writer.writerows([{k: "" if r.get(k) is None else r[k] for k in fields} for r in rows])


def write_bench(out: Path, problem_dicts, rows, *, force: bool) -> Path:
    """The folder, whole or not at all: bench.csv (one row a run), summary.md
    and summary.csv (per method), bench.png and problem-NNN.toml."""
    from swerve.analysis.scenes import toml_text
    from swerve.output import write_folder

    summary = summarize_bench(rows)

    def fill(tmp: Path) -> list[str]:
        write_csv(tmp / "bench.csv", rows, COLUMNS)
        write_csv(tmp / "summary.csv", summary, summary[0].keys())
        (tmp / "summary.md").write_text(bench_markdown(summary) + "\n")
        bench_figure(tmp / "bench.png", rows)
        files = ["bench.csv", "summary.csv", "summary.md", "bench.png"]
        for i, data in enumerate(problem_dicts):
            files.append(f"problem-{i:03d}.toml")
            (tmp / files[-1]).write_text(toml_text(data))
        return files

    return write_folder(out, fill, force=force)
