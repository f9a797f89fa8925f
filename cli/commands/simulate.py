"""``swerve simulate``: one run of the scenario, its summary printed."""

from __future__ import annotations

import json
import sys
from contextlib import nullcontext

from swerve.commands import EXIT_CHECK_FAILED, EXIT_RUN_FAILED
from swerve.commands.inputs import scenario_of
from swerve.commands.options import add_budget_option, add_scenario_options
from swerve.diagrams.summary import json_help


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "simulate",
        help="run one variant of the experiment and print its summary",
        description=(
            "Simulate the paper's experiment (or a scenario file): the 2-link arm follows the "
            "reference past the cylindrical obstacle, with the chosen time scaling. Prints peak "
            "joint rates, clearance to the obstacle, settle time and final error. Options "
            "override the scenario's values."
        ),
    )
    add_scenario_options(parser)
    add_budget_option(parser, "simulate")
    parser.add_argument(
        "--traces",
        metavar="FILE",
        help="also write the run's traces as CSV (one column per signal, units in the header)",
    )
    parser.add_argument(
        "--force", action="store_true", help="replace the --traces file if it exists"
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="exit with code 3 when the run collides with the obstacle or a joint rate exceeds "
        "V_max (a warning line on stderr says which, with or without --check)",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help=json_help(),
    )


def run(args) -> int:
    from swerve.analysis.output import check_new_file, output_lock, write_file
    from swerve.analysis.run_files import trace_columns, write_traces_csv
    from swerve.commands.failed_runs import save_failed_traces
    from swerve.diagrams.run import SimulationError, simulate

    traces_path = None
    if args.traces is not None:
        traces_path = check_new_file(
            args.traces, force=args.force, what=f"--traces {args.traces}", suffixes=(".csv",)
        )
    scenario = scenario_of(args)
    lock = output_lock(traces_path, f"--traces {traces_path}") if traces_path else nullcontext()
    with lock:
        try:
            result = simulate(scenario)
            code = 0
        except SimulationError as err:
            result, code = err.result, EXIT_RUN_FAILED
            print(f"swerve simulate: {err}", file=sys.stderr)
        if traces_path is not None:
            write_file(
                traces_path,
                lambda tmp: write_traces_csv(tmp, result, trace_columns(scenario)),
                force=args.force,
                what=f"--traces {traces_path}",
            )
            print(f"swerve simulate: traces written to {traces_path}", file=sys.stderr)
        elif code:
            save_failed_traces(result, result.summary.variant or "run", "simulate")
    print(json.dumps(result.summary.as_dict()) if args.json else result.summary.table())
    warnings = run_warnings(result)
    for line in warnings:
        print(f"swerve simulate: warning: {line}", file=sys.stderr)
    if code == 0 and warnings and args.check:
        return EXIT_CHECK_FAILED
    return code


def run_warnings(result) -> list[str]:
    """What a finished run did that the method promises it would not."""
    s, traces = result.summary, result.traces
    out = []
    if s.collided:
        i = int(traces["clearance"].argmin())
        out.append(
            f"the arm collided with the obstacle: clearance {s.min_clearance_m:.4f} m at "
            f"t = {traces['t'][i]:.3f} s"
        )
    if s.rate_violation:
        rates = s.max_joint_rate
        out.append(
            f"a joint rate exceeded V_max = {s.vmax:g} rad/s: peak "
            f"{max(rates):.3f} rad/s (joint {rates.index(max(rates)) + 1}), "
            f"{s.time_above_vmax_s:.3f} s above it"
        )
    return out
