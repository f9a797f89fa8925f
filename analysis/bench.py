"""``swerve bench``: every method on every random problem, on Dask.

Problems (seeded, deterministic): single-obstacle scenes of analysis.scenes
(``draw_scene(i, seed, counts=(1,))``), placed as the arm's problem space says:
for the paper's arm a cylinder whose joint-space image is one bounded
component, its region fitted from the geometry, a reference between start and
goal outside S2 that crosses S1, V_max and the reference's speed drawn from
analysis.scenes' stated ranges; for any other arm a sphere on the arm
(analysis.arm_problems). Each problem is a plain dict (a scenario
file's content) and is written as ``problem-NNN.toml``, so any one reruns with
``swerve simulate --scenario``.

Each task ships one (problem, method) pair to a Dask worker, which builds the
diagram there (pydrake Diagrams do not pickle) and returns one row of plain
numbers; the cluster and its client are swerve.analysis.bench_cluster's. The
table is complete or the bench fails.
"""

from __future__ import annotations

import csv
import logging
import math
import re
import time
from pathlib import Path

import numpy as np

from swerve.analysis.bench_cluster import TASK_RETRIES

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
    "time_to_goal_s",
    "joint_path_rad",
    "tip_path_m",
    "peak_torque_nm",
    "controller_median_us",
    "controller_p99_us",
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
for the other methods). time_to_goal_s, joint_path_rad and tip_path_m are the
summary's (the time after which every joint stays within SETTLED of the goal;
the lengths of the path in joint space and of the tip's); controller_median_us
and controller_p99_us the controller's time per control update (one torque
evaluation; one differential-IK solve for diffik), as local-planner benchmarks
report time to goal, path length, clearance and solver time. us_per_evaluation is the run's
AdvanceTo wall time over its derivative evaluations (the whole diagram, plant
included), wall_s the whole task's (building the diagram, fitting the region,
simulating, summarising): both depend on the machine and its load, unlike every
other column."""


def draw_problem(index: int, seed: int, grid: int | None = None, base=None) -> dict | None:
    """Draw ``index`` of the stream ``seed``: a problem's scenario dict, or
    None where the draw finds no problem (deterministic per index). ``base``:
    the arm's scenario (the paper's when None), its obstacles placed as the
    arm's problem space says (swerve.analysis.scenes.draw_scene: cylinders
    about the paper's arm, spheres on any other)."""
    return draw_with_reasons(index, seed, grid, base)[0]


def draw_with_reasons(
    index: int, seed: int, grid: int | None = None, base=None
) -> tuple[dict | None, list[str]]:
    """draw_problem's problem (or None) and why each refused draw of the index
    was refused (the checks' messages, in order)."""
    from swerve.analysis.scenes import SCENE_GRID, draw_scene

    why: list[str] = []
    scene = draw_scene(index, seed, (1,), base, SCENE_GRID if grid is None else grid, why)
    if scene.data is None and not why:
        why.append(scene.refused)
    return scene.data, why


_FIGURE = re.compile(r"(?<![A-Za-z_])[-+]?\d+(\.\d+)?(e[-+]?\d+)?")


def refusal_reason(message: str) -> str:
    """The reason class of a refused draw: the refusal's key and the head of
    what it says (up to its first parenthesis, semicolon or colon), with its
    figures and indices masked as #, so that draws refused by the same check
    count together."""
    key, equals, rest = message.partition(" = ")
    if not equals:  # a reason the draw gives itself: "key: what"
        key, _, rest = message.partition(": ")
    elif ": " in rest:  # a ScenarioError's "key = value: what"
        rest = rest.split(": ", 1)[1]
    head = re.split(r" \(|; |: ", rest, maxsplit=1)[0]
    return _FIGURE.sub("#", f"{key}: {head}")


def refusal_table(draws) -> list[dict]:
    """Refused draws counted by reason (refusal_reason), the most common
    first: ``draws`` is each index's (found, reasons), as problems collects them."""
    import collections

    counts = collections.Counter(refusal_reason(w) for _, reasons in draws for w in reasons)
    return [{"reason": r, "draws": n} for r, n in counts.most_common()]


def draws_markdown(draws) -> str:
    """The problems' draws, for summary.md: how many indices were drawn, how
    many found no problem (each index draws until one passes its checks, at
    most MAX_DRAWS of analysis.scenes or analysis.arm_problems), and the
    refused draws by reason."""
    found = sum(ok for ok, _ in draws)
    refused = sum(len(r) for _, r in draws)
    lines = [
        f"{found} problems from {len(draws)} indices ({len(draws) - found} found none within "
        f"their draws); {found + refused} draws, {refused} of them refused:",
        "",
        "| reason a draw was refused | draws |",
        "|---|---|",
    ]
    lines += [f"| {r['reason']} | {r['draws']} |" for r in refusal_table(draws)]
    return "\n".join(lines)


def problems(
    count: int, seed: int = 0, grid: int | None = None, client=None, base=None, draws=None
) -> list[dict]:
    """``count`` single-obstacle problems of the stream ``seed`` for the arm of
    ``base`` (the paper's when None), as scenario dicts: the first ``count``
    draws that find a problem, in index order (deterministic). With a Dask
    ``client`` the draws run on its workers (each draw fits its obstacle's
    region: about 0.7 s for the paper's arm, seconds in n joints), ``count``
    at a time and then as many more as were refused; the same problems
    either way. ``draws``, when given (a list), collects each index's (found,
    reasons its refused draws give), in index order."""
    out: list[dict] = []
    index = 0
    while len(out) < count:
        batch = range(index, index + count - len(out))
        if client is None:
            drawn = [draw_with_reasons(i, seed, grid, base) for i in batch]
        else:
            futures = [
                client.submit(
                    draw_with_reasons,
                    i,
                    seed,
                    grid,
                    base,
                    key=f"draw-{seed}-{i}",
                    retries=TASK_RETRIES,
                )
                for i in batch
            ]
            drawn = client.gather(futures)
        index = batch.stop
        out += [data for data, _ in drawn if data is not None]
        if draws is not None:
            draws += [(data is not None, why) for data, why in drawn]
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
        result = simulate(scenario, time_controller=True)
    except SimulationError as err:
        result = err.result
    except Exception as err:  # a defect in one method must not cost the others' results
        return _failed_row(problem, method, scenario, f"{type(err).__name__}: {err}")
    s = result.summary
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
        "time_to_goal_s": s.time_to_goal_s,
        "joint_path_rad": s.joint_path_rad,
        "tip_path_m": s.tip_path_m,
        "controller_median_us": s.controller_time_median_us,
        "controller_p99_us": s.controller_time_p99_us,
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
                "median_settle_time_s": _median(values("settle_time_s")),
                "median_us_per_evaluation": float(np.median(values("us_per_evaluation"))),
                "median_time_to_goal_s": _median(values("time_to_goal_s")),
                "median_joint_path_rad": _median(values("joint_path_rad")),
                "median_tip_path_m": _median(values("tip_path_m")),
                "median_controller_us": _median(values("controller_median_us")),
                "p99_controller_us": _median(values("controller_p99_us")),
                "settled": len(values("settle_time_s")),
                "reached_goal": len(values("time_to_goal_s")),
            }
        )
    return out


def _median(values) -> float:
    return float(np.median(values)) if values else math.nan


def _of_runs(median: float, got: int, runs: int) -> str:
    """A median over the runs that got there, with how many did where some did not."""
    if not got:
        return f"none of {runs}"
    return f"{median:.2f}" if got == runs else f"{median:.2f} ({got} of {runs})"


def bench_markdown(summary) -> str:
    lines = [
        "| method | runs | success (95 % interval) | collisions | median min clearance (mm) | "
        "worst peak / V_max | median settle time (s) | median time to goal (s) | "
        "median joint path (rad) | median tip path (m) | controller time per update, "
        "median / p99 (us) | median us / evaluation |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['method']} | {s['runs']} | {100 * s['success_rate']:.1f} % "
            f"({100 * s['success_low']:.1f}-{100 * s['success_high']:.1f}) | {s['collisions']} | "
            f"{1000 * s['median_min_clearance_m']:.1f} | {s['worst_peak_over_vmax']:.3f} | "
            f"{_of_runs(s['median_settle_time_s'], s['settled'], s['runs'])} | "
            f"{_of_runs(s['median_time_to_goal_s'], s['reached_goal'], s['runs'])} | "
            f"{s['median_joint_path_rad']:.2f} | {s['median_tip_path_m']:.2f} | "
            f"{s['median_controller_us']:.0f} / {s['p99_controller_us']:.0f} | "
            f"{s['median_us_per_evaluation']:.0f} |"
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


def write_bench(out: Path, problem_dicts, rows, *, force: bool, draws=None) -> Path:
    """The folder, whole or not at all: bench.csv (one row a run), summary.md
    and summary.csv (per method), bench.png and problem-NNN.toml; with the
    problems' ``draws`` (problems collects them), refusals.csv (the refused
    draws by reason) and their table in summary.md."""
    from swerve.analysis.output import write_folder
    from swerve.analysis.scenes import toml_text

    summary = summarize_bench(rows)

    def fill(tmp: Path) -> list[str]:
        write_csv(tmp / "bench.csv", rows, COLUMNS)
        write_csv(tmp / "summary.csv", summary, summary[0].keys())
        text = bench_markdown(summary) + "\n"
        files = ["bench.csv", "summary.csv", "summary.md", "bench.png"]
        if draws is not None:
            text += "\n" + draws_markdown(draws) + "\n"
            write_csv(tmp / "refusals.csv", refusal_table(draws), ("reason", "draws"))
            files.append("refusals.csv")
        (tmp / "summary.md").write_text(text)
        bench_figure(tmp / "bench.png", rows)
        for i, data in enumerate(problem_dicts):
            files.append(f"problem-{i:03d}.toml")
            (tmp / files[-1]).write_text(toml_text(data))
        return files

    return write_folder(out, fill, force=force)
