"""The ``swerve`` command line."""

from __future__ import annotations

import argparse
import json
import math
import sys

from swerve.diagrams.scenario import PAPER, VARIANTS

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 1


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swerve",
        description=(
            "Online obstacle avoidance for a 2-link arm with joint-rate constraints: the "
            "control system of 'Obstacle Avoidance of Manipulators with Rate Constraints' "
            "as a Drake diagram."
        ),
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sim = commands.add_parser(
        "simulate",
        help="run the paper's experiment (Section 4.3) and print its summary",
        description=(
            "Simulate the paper's experiment: the 2-link arm follows reference (38) past "
            "the cylindrical obstacle, with the chosen time scaling. Prints peak joint "
            "rates, clearance to the obstacle, settle time and final error."
        ),
    )
    sim.add_argument(
        "--variant",
        choices=VARIANTS,
        default="full",
        help=(
            "none: no time scaling; feedforward: the reference's time scaling eta only; "
            "full: eta and the feedback time scales s1, s2 (default: %(default)s)"
        ),
    )
    sim.add_argument(
        "--vmax",
        type=_positive_float,
        default=PAPER.vmax,
        metavar="V",
        help="joint-rate bound V_max of (19), rad/s (default: %(default)s)",
    )
    sim.add_argument(
        "--gamma",
        type=_nonnegative_float,
        nargs=2,
        default=list(PAPER.gamma),
        metavar=("G1", "G2"),
        help="gamma1 gamma2 of (30)-(31), >= 0 (default: %(default)s)",
    )
    sim.add_argument(
        "--duration",
        type=_positive_float,
        default=PAPER.duration,
        metavar="T",
        help="simulated time, s (default: %(default)s)",
    )
    sim.add_argument(
        "--control-period",
        type=_positive_float,
        default=None,
        metavar="T",
        help=(
            "run the controller as a digital one, sampled every T s with a zero-order "
            "hold on the torque (e.g. 0.001); continuous-time when absent"
        ),
    )
    sim.add_argument(
        "--json",
        action="store_true",
        help=(
            "print one JSON object: variant, max_joint_rate (rad/s per joint), "
            "min_clearance_m, reference_min_clearance_m, collided, settle_time_s, "
            "final_error_rad, sim_wall_s and more"
        ),
    )
    paper = commands.add_parser(
        "paper",
        help="run the three variants and write the paper's figures and a report",
        description=(
            "Run the paper's experiment in all three variants (none, feedforward, full) and "
            "write into DIR: the diagram graph, Figures 4-8, clearance, time scales and "
            "torques, a summary table (Markdown and CSV), the traces (CSV), a Meshcat "
            "animation of the full variant (HTML) and report.md linking them."
        ),
    )
    paper.add_argument(
        "--out",
        default="results/paper",
        metavar="DIR",
        help="the report folder (default: %(default)s); written whole or not at all",
    )
    paper.add_argument("--force", action="store_true", help="replace DIR if it exists")
    paper.add_argument(
        "--no-animation", action="store_true", help="skip the Meshcat animation (saves ~4 s)"
    )
    graph = commands.add_parser(
        "graph",
        help="write the diagram graph (SVG, PNG, PDF or DOT)",
        description=(
            "Draw the Swerve diagram (Drake's GetGraphvizString, laid out by Graphviz's dot; "
            "the loggers left out) into FILE, in the format of its suffix: .svg, .png, .pdf "
            "or .dot."
        ),
    )
    graph.add_argument(
        "--out", default="diagram.svg", metavar="FILE", help="output file (default: %(default)s)"
    )
    graph.add_argument(
        "--variant", choices=VARIANTS, default="full", help="which variant (default: full)"
    )
    graph.add_argument(
        "--max-depth",
        type=int,
        default=1,
        metavar="N",
        help="how deep to draw nested diagrams (default: %(default)s)",
    )
    graph.add_argument("--force", action="store_true", help="replace FILE if it exists")
    return parser


def _paper(args) -> int:
    from swerve.analysis.report import OutputExists, write_paper_report

    def progress(line):
        print(line, file=sys.stderr, flush=True)

    try:
        out, _ = write_paper_report(
            args.out, force=args.force, animation=not args.no_animation, progress=progress
        )
    except OutputExists as err:
        print(f"swerve paper: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(out / "report.md")
    return 0


def _graph(args) -> int:
    from pathlib import Path

    from swerve.analysis.graph import FORMATS, write_diagram_graph

    out = Path(args.out)
    fmt = out.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        print(
            f"swerve graph: error: --out {args.out}: the suffix must be one of "
            f"{', '.join('.' + f for f in FORMATS)}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    if out.exists() and not args.force:
        print(f"swerve graph: error: {out} exists; pass --force to replace it", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.max_depth < 0:
        print("swerve graph: error: --max-depth must be >= 0", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not out.parent.is_dir():
        print(f"swerve graph: error: no folder {out.parent}", file=sys.stderr)
        return EXIT_BAD_INPUT
    write_diagram_graph(out, PAPER, variant=args.variant, max_depth=args.max_depth)
    print(out)
    return 0


def _format_table(summary: dict) -> str:
    def fmt(value):
        if value is None:
            return "never"
        if isinstance(value, bool):
            return "yes" if value else "no"
        if isinstance(value, float):
            return f"{value:.4g}"
        if isinstance(value, list):
            return ", ".join(fmt(v) for v in value)
        return str(value)

    rows = [
        ("variant", summary["variant"]),
        ("V_max (rad/s)", summary["vmax"]),
        ("controller", summary["controller"]),
        ("peak joint rate (rad/s)", summary["max_joint_rate"]),
        ("time above V_max (s)", summary["time_above_vmax_s"]),
        ("min clearance (m)", summary["min_clearance_m"]),
        ("reference's min clearance (m)", summary["reference_min_clearance_m"]),
        ("collided", summary["collided"]),
        ("settle time (s)", summary["settle_time_s"]),
        ("final error (rad)", summary["final_error_rad"]),
        ("peak torque (N m)", summary["peak_torque_nm"]),
        ("simulation wall time (s)", summary["sim_wall_s"]),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {fmt(v)}" for k, v in rows)


def _simulate(args) -> int:
    from swerve.diagrams.run import SimulationError, simulate

    try:
        scenario = PAPER.replace(
            vmax=args.vmax,
            gamma=tuple(args.gamma),
            duration=args.duration,
            control_period=args.control_period,
        )
    except ValueError as err:
        print(f"swerve simulate: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        result = simulate(scenario, variant=args.variant)
    except SimulationError as err:
        print(f"swerve simulate: {err}", file=sys.stderr)
        summary, code = err.result.summary, EXIT_RUN_FAILED
    else:
        summary, code = result.summary, 0
    if args.json:
        print(json.dumps(summary))
    else:
        print(_format_table(summary))
    return code


def main(argv=None) -> int:
    args = _build_parser().parse_args(argv)
    commands = {"simulate": _simulate, "paper": _paper, "graph": _graph}
    return commands[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
