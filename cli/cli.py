"""The ``swerve`` command line: simulate, paper, graph, limits.

Exit codes: 0 done; 1 a run failed (its traces are saved); 2 bad input (nothing
was run or written).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from swerve.diagrams.scenario import PAPER, VARIANTS

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2


class BadInput(Exception):
    """Input the command refuses before running anything."""


def _number(low: float, strict: bool):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or not (value > low if strict else value >= low):
            raise argparse.ArgumentTypeError(
                f"expected a finite number {'>' if strict else '>='} {low:g}, got {text!r}"
            )
        return value

    return parse


_positive = _number(0.0, strict=True)
_nonnegative = _number(0.0, strict=False)


def _add_scenario_options(parser, *, variant: bool = True) -> None:
    parser.add_argument(
        "--scenario",
        metavar="FILE",
        help="a scenario file (TOML; see docs/scenario.md); the paper's experiment when absent",
    )
    if variant:
        parser.add_argument(
            "--variant",
            choices=VARIANTS,
            help=(
                "none: no time scaling; feedforward: the reference's time scaling eta only; "
                "full: eta and the feedback time scales s1, s2 (default: the scenario's; "
                "full for the paper)"
            ),
        )
    parser.add_argument(
        "--vmax",
        type=_positive,
        metavar="V",
        help="joint-rate bound V_max of (19), rad/s (paper: 5)",
    )
    parser.add_argument(
        "--gamma",
        type=_nonnegative,
        nargs=2,
        metavar=("G1", "G2"),
        help="gamma1 gamma2 of (30)-(31), >= 0 (paper: 10 5)",
    )
    parser.add_argument(
        "--duration", type=_positive, metavar="T", help="simulated time, s (paper: 6)"
    )
    parser.add_argument(
        "--control-period",
        type=_positive,
        metavar="T",
        help=(
            "run the controller as a digital one, sampled every T s with a zero-order hold on "
            "the torque (e.g. 0.001); continuous-time when absent"
        ),
    )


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
        help="run one variant of the experiment and print its summary",
        description=(
            "Simulate the paper's experiment (or a scenario file): the 2-link arm follows the "
            "reference past the cylindrical obstacle, with the chosen time scaling. Prints peak "
            "joint rates, clearance to the obstacle, settle time and final error. Options "
            "override the scenario's values."
        ),
    )
    _add_scenario_options(sim)
    sim.add_argument(
        "--traces",
        metavar="FILE",
        help="also write the run's traces as CSV (one column per signal, units in the header)",
    )
    sim.add_argument("--force", action="store_true", help="replace the --traces file if it exists")
    sim.add_argument(
        "--json",
        action="store_true",
        help=(
            "print one JSON object: variant, max_joint_rate (rad/s per joint), rate_violation, "
            "min_clearance_m, reference_min_clearance_m, collided, settle_time_s, "
            "final_error_rad, sim_wall_s and more"
        ),
    )

    paper = commands.add_parser(
        "paper",
        help="run the three variants and write the paper's figures and a report",
        description=(
            "Run the experiment (the paper's, or a scenario file's) in all three variants (none, "
            "feedforward, full) and write into DIR: the diagram graph, Figures 4-8, clearance, "
            "time scales and torques, a summary table (Markdown and CSV), the traces (CSV), a "
            "Meshcat animation of the full variant (HTML) and report.md linking them."
        ),
    )
    _add_scenario_options(paper, variant=False)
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

    limits = commands.add_parser(
        "limits",
        help="run the full variant where the method is pushed to its limits; print the table",
        description=(
            "Run the full variant with the controller's model off by +-20 %, torque saturation "
            "at 60 and 25 N m, sensor noise, a digital controller at 1 and 5 ms, a second "
            "reference and V_max of 4 and 6, and print the README's Limits table (Markdown)."
        ),
    )
    limits.add_argument("--json", action="store_true", help="print the rows as JSON instead")
    return parser


def _scenario(args):
    """The scenario the options describe; raises BadInput."""
    from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario
    from swerve.diagrams.swerve_diagram import check_scenario
    from swerve.systems.checks import ScenarioError

    try:
        scenario = load_scenario(args.scenario) if args.scenario else PAPER
    except ScenarioFileError as err:
        raise BadInput(str(err)) from None
    overrides = {
        "variant": getattr(args, "variant", None),
        "vmax": args.vmax,
        "gamma": tuple(args.gamma) if args.gamma else None,
        "duration": args.duration,
        "control_period": args.control_period,
    }
    try:
        scenario = scenario.replace(**overrides)
        check_scenario(scenario)
    except ScenarioError as err:
        where = f"{args.scenario}: " if args.scenario else ""
        raise BadInput(f"{where}{err}") from None
    return scenario


def _check_new_file(path: Path, force: bool, option: str) -> None:
    if path.exists() and (path.is_dir() or not force):
        raise BadInput(f"{option} {path}: exists; pass --force to replace it")
    if not path.parent.is_dir():
        raise BadInput(f"{option} {path}: no folder {path.parent}")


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
        ("rate above V_max (rad/s)", summary["rate_violation"]),
        ("time above V_max (s)", summary["time_above_vmax_s"]),
        ("min clearance (m)", summary["min_clearance_m"]),
        ("reference's min clearance (m)", summary["reference_min_clearance_m"]),
        ("collided", summary["collided"]),
        ("entered S1", summary["entered_s1"]),
        ("settle time (s)", summary["settle_time_s"]),
        ("final error (rad)", summary["final_error_rad"]),
        ("peak torque (N m)", summary["peak_torque_nm"]),
        ("simulation wall time (s)", summary["sim_wall_s"]),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {fmt(v)}" for k, v in rows)


def _simulate(args) -> int:
    from swerve.analysis.report import write_traces_csv
    from swerve.diagrams.run import SimulationError, simulate

    scenario = _scenario(args)
    traces_path = Path(args.traces) if args.traces else None
    if traces_path is not None:
        _check_new_file(traces_path, args.force, "--traces")
        if traces_path.suffix.lower() != ".csv":
            raise BadInput(f"--traces {traces_path}: must be a .csv file")
    try:
        result = simulate(scenario)
        code = 0
    except SimulationError as err:
        result, code = err.result, EXIT_RUN_FAILED
        print(f"swerve simulate: {err}", file=sys.stderr)
        if traces_path is None:  # a failed run's traces are never lost
            stamp = time.strftime("%Y%m%d-%H%M%S")
            traces_path = Path("results", "failed", f"{stamp}-{result.summary['variant']}.csv")
            os.makedirs(traces_path.parent, exist_ok=True)
    if traces_path is not None:
        write_traces_csv(traces_path, result)
        print(f"swerve simulate: traces written to {traces_path}", file=sys.stderr)
    print(json.dumps(result.summary) if args.json else _format_table(result.summary))
    return code


def _paper(args) -> int:
    from swerve.analysis.report import OutputExists, write_paper_report

    scenario = _scenario(args)
    try:
        out, _ = write_paper_report(
            args.out,
            force=args.force,
            scenario=scenario,
            animation=not args.no_animation,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
        )
    except OutputExists as err:
        raise BadInput(str(err)) from None
    print(out / "report.md")
    return 0


def _graph(args) -> int:
    from swerve.analysis.graph import FORMATS, write_diagram_graph

    out = Path(args.out)
    if out.suffix.lstrip(".").lower() not in FORMATS:
        raise BadInput(
            f"--out {args.out}: the suffix must be one of {', '.join('.' + f for f in FORMATS)}"
        )
    _check_new_file(out, args.force, "--out")
    if args.max_depth < 0:
        raise BadInput(f"--max-depth {args.max_depth}: must be >= 0")
    write_diagram_graph(out, PAPER, variant=args.variant, max_depth=args.max_depth)
    print(out)
    return 0


def _limits(args) -> int:
    from swerve.analysis.limits import limits_markdown, run_limits

    rows = run_limits(progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(json.dumps(rows) if args.json else limits_markdown(rows))
    return 0


def main(argv=None) -> int:
    args = _build_parser().parse_args(argv)
    commands = {"simulate": _simulate, "paper": _paper, "graph": _graph, "limits": _limits}
    try:
        return commands[args.command](args)
    except BadInput as err:
        print(f"swerve {args.command}: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
