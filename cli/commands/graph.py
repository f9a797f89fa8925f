"""``swerve graph``: the diagram's graph, drawn into a file."""

from __future__ import annotations

from pathlib import Path

from swerve.commands import BadInput
from swerve.commands.inputs import scenario_of
from swerve.commands.options import add_budget_option, add_scenario_options, bounded_int


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "graph",
        help="write the diagram graph (SVG, PNG, PDF or DOT)",
        description=(
            "Draw the Swerve diagram (Drake's GetGraphvizString, laid out by Graphviz's dot; "
            "the loggers left out) into FILE, in the format of its suffix: .svg, .png, .pdf "
            "or .dot."
        ),
    )
    parser.add_argument(
        "--out", default="diagram.svg", metavar="FILE", help="output file (default: %(default)s)"
    )
    add_scenario_options(parser)
    parser.add_argument(
        "--max-depth",
        type=bounded_int("--max-depth"),
        default=1,
        metavar="N",
        help="how deep to draw nested diagrams (default: %(default)s)",
    )
    parser.add_argument("--force", action="store_true", help="replace FILE if it exists")
    add_budget_option(parser, "graph")


def run(args) -> int:
    from swerve.analysis.graph import FORMATS, write_diagram_graph
    from swerve.analysis.output import check_new_file

    out = args.out
    if str(out) and Path(out).suffix.lstrip(".").lower() not in FORMATS:
        raise BadInput(
            f"--out {args.out}: the suffix must be one of {', '.join('.' + f for f in FORMATS)}"
        )
    out = check_new_file(out, force=args.force, what=f"--out {args.out}")
    scenario = scenario_of(args)
    write_diagram_graph(out, scenario, max_depth=args.max_depth, force=args.force)
    print(out)
    return 0
