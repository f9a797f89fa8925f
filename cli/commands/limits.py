"""``swerve limits``: a variant pushed to the method's limits; the Limits table."""

from __future__ import annotations

import json
import sys

from swerve.commands.options import add_budget_option
from swerve.diagrams.variants import METHODS


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "limits",
        help="run the full variant where the method is pushed to its limits; print the table",
        description=(
            "Run the full variant with the controller's model off by +-20 %, torque saturation "
            "at 60 and 25 N m, sensor noise, a digital controller at 1 and 5 ms, a second "
            "reference and V_max of 4 and 6, and print the Limits table of docs/limits.md "
            "(Markdown)."
        ),
    )
    parser.add_argument("--json", action="store_true", help="print the rows as JSON instead")
    parser.add_argument(
        "--variant",
        choices=METHODS,
        default="full",
        help="which variant to push to its limits (default: full, the paper's)",
    )
    add_budget_option(parser, "limits")


def run(args) -> int:
    from swerve.analysis.limits import limits_markdown, run_limits
    from swerve.commands.failed_runs import save_failed_traces

    def failed(case, result):
        save_failed_traces(result, case.name.replace(" ", "_").replace("/", "_"), "limits")

    rows = run_limits(
        progress=lambda line: print(line, file=sys.stderr, flush=True),
        on_failure=failed,
        variant=args.variant,
    )
    if args.json:
        rows = [row | {"summary": row["summary"].as_dict()} for row in rows]
    print(json.dumps(rows) if args.json else limits_markdown(rows))
    return 0
