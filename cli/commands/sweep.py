"""``swerve sweep``: V_max x reference x variant on the scenario; the table and a figure."""

from __future__ import annotations

import json
import sys

from swerve.analysis.sweep import REFERENCE_NAMES
from swerve.commands import BadInput
from swerve.commands.inputs import input_files, scenario_of
from swerve.commands.options import Distinct, add_budget_option, bounded, bounded_int
from swerve.diagrams.variants import VARIANTS
from swerve.systems.checks import ScenarioError


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "sweep",
        help="run V_max x reference x variant; print the table, write CSV and a figure",
        description=(
            "Run every V_max x reference x variant of the grid (the options, or a grid file) on "
            "the scenario (the paper's, or --scenario), each run long enough to settle, and "
            "write into DIR: sweep.csv (one row per run), sweep.md (per variant and V_max: the "
            "worst peak rate / V_max, collisions, unsettled runs, the worst settle delay after "
            "the reference ends) and sweep_peak_rate.png. The table is printed too."
        ),
    )
    parser.add_argument("--scenario", metavar="FILE", help="the scenario (default: the paper's)")
    parser.add_argument(
        "--grid",
        metavar="FILE",
        help="a grid file (TOML): vmax = [...], references = [...], random = N, seed = S, "
        "variants = [...]; options given as well override it",
    )
    parser.add_argument(
        "--vmax",
        type=bounded("control.vmax"),
        nargs="+",
        action=Distinct,
        metavar="V",
        help="the V_max values, rad/s, each at most once (default: 1 1.5 2 3 4 5 6 8)",
    )
    parser.add_argument(
        "--references",
        nargs="+",
        action=Distinct,
        choices=REFERENCE_NAMES,
        help="paper: (38); reverse: (38) backwards; B: the Limits table's diagonal; random: "
        "references across S1; each at most once (default: all four)",
    )
    parser.add_argument(
        "--random",
        type=bounded_int("--random"),
        metavar="N",
        help="how many random references (default: 10)",
    )
    parser.add_argument(
        "--seed", type=bounded_int("--seed"), metavar="S", help="their seed (default: 0)"
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        action=Distinct,
        choices=VARIANTS,
        help="which of Swerve's variants, each at most once (default: full governed)",
    )
    parser.add_argument(
        "--out", default="results/sweep", metavar="DIR", help="output folder (default: %(default)s)"
    )
    parser.add_argument("--force", action="store_true", help="replace DIR if Swerve wrote it")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON instead")
    add_budget_option(parser, "sweep")


def run(args) -> int:
    from swerve.analysis.output import check_report_folder, output_lock
    from swerve.analysis.sweep import run_sweep, sweep_applies, sweep_markdown, write_sweep
    from swerve.commands.failed_runs import save_failed_traces

    out = check_report_folder(
        args.out, force=args.force, what=f"--out {args.out}", protect=input_files(args)
    )
    base = scenario_of(args, runs_variant=False)
    if not sweep_applies(base):
        raise BadInput(
            f"--scenario {args.scenario}: swerve sweep runs the paper's references on an arm of "
            f"two joints, and this arm has {base.num_joints}; `swerve bench --scenario` draws "
            "random problems for any arm"
        )
    grid = _grid(args)
    with output_lock(out, f"--out {out}"):  # a second sweep into DIR refuses at once
        rows = run_sweep(
            grid,
            base,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
            on_failure=lambda label, result: save_failed_traces(result, label, "sweep"),
        )
        write_sweep(out, rows, force=args.force)
    print(json.dumps(rows) if args.json else sweep_markdown(rows))
    print(f"swerve sweep: wrote {out}/sweep.csv, sweep.md and sweep_peak_rate.png", file=sys.stderr)
    return 0


def _grid(args):
    """The sweep's grid: the --grid file's (or the default grid), the options
    given in place of its values, checked; BadInput names where a refused value
    came from (the option, the file, or the grid)."""
    import dataclasses

    from swerve.analysis.sweep import SweepGrid, grid_from_dict
    from swerve.diagrams.scenario_file import ScenarioFileError, read_toml

    try:
        grid = (
            grid_from_dict(read_toml(args.grid, "grid file"), "") if args.grid is not None else None
        )
    except ScenarioFileError as err:
        raise BadInput(str(err)) from None
    except ScenarioError as err:
        raise BadInput(f"{args.grid}: {err}") from None
    grid = grid or SweepGrid()
    overrides = {
        "vmaxes": tuple(args.vmax) if args.vmax else None,
        "references": tuple(args.references) if args.references else None,
        "random": args.random,
        "seed": args.seed,
        "variants": tuple(args.variants) if args.variants else None,
    }
    grid = dataclasses.replace(grid, **{k: v for k, v in overrides.items() if v is not None})
    try:
        grid.check()
    except ScenarioError as err:
        flag = {"vmax": "--vmax", "references": "--references", "random": "--random"}
        given = flag.get(err.key, "--variants")
        source = given if getattr(args, given[2:]) is not None else args.grid or "the grid"
        raise BadInput(f"{source}: {err}") from None
    return grid
