"""``swerve paper``: every variant the arm runs; the figures and the report."""

from __future__ import annotations

import sys

from swerve.commands import EXIT_RUN_FAILED
from swerve.commands.inputs import input_files, scenario_of
from swerve.commands.options import add_budget_option, add_scenario_options


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "paper",
        help="run every variant and write the paper's figures and a report",
        description=(
            "Run the experiment (the paper's, or a scenario file's) in every variant the arm "
            "runs (the paper's none, feedforward and full, and Swerve's governed; full needs "
            "two joints) and write into DIR: the diagram graph, Figures 4-8 (for an arm of n "
            "joints: the joint rates and angles per joint, joint space in the region's planes "
            "and the work space in 3-D), clearance, time scales and torques, a summary table "
            "(Markdown and CSV), the traces (CSV), a Meshcat animation of the featured variant "
            "(HTML) and report.md linking them."
        ),
    )
    add_scenario_options(parser, variant=False)
    add_budget_option(parser, "paper")
    parser.add_argument(
        "--out",
        default="results/paper",
        metavar="DIR",
        help="the report folder (default: %(default)s); written whole or not at all",
    )
    parser.add_argument("--force", action="store_true", help="replace DIR if it exists")
    parser.add_argument(
        "--no-animation", action="store_true", help="skip the Meshcat animation (saves ~4 s)"
    )


def run(args) -> int:
    from swerve.analysis.output import check_report_folder
    from swerve.analysis.report import write_paper_report
    from swerve.commands.failed_runs import save_failed_traces
    from swerve.diagrams.run import SimulationError

    out = check_report_folder(
        args.out, force=args.force, what=f"--out {args.out}", protect=input_files(args)
    )
    scenario = scenario_of(args, runs_variant=False)
    try:
        out, _ = write_paper_report(
            out,
            force=args.force,
            scenario=scenario,
            animation=not args.no_animation,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
        )
    except SimulationError as err:
        print(f"swerve paper: {err}; nothing written to {out}", file=sys.stderr)
        save_failed_traces(err.result, err.result.summary.variant or "run", "paper")
        return EXIT_RUN_FAILED
    print(out / "report.md")
    return 0
