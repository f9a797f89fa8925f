"""The ``swerve`` command line: simulate, paper, graph, limits.

Exit codes: 0 done; 1 a run failed (its traces are saved) or an output could
not be written; 2 bad input (nothing was run or written); 3 (simulate
--check) the run collided or exceeded V_max; 130 interrupted
(Ctrl-C), 143 terminated (SIGTERM) and 129 hung up (SIGHUP: the terminal
closed), with nothing written. No path prints a
traceback (set SWERVE_DEBUG=1 to see one for an internal error).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import time
import warnings
from contextlib import nullcontext
from pathlib import Path

from swerve.analysis.sweep import REFERENCE_NAMES
from swerve.diagrams.summary import json_help
from swerve.diagrams.variants import (
    ANY_ARM_METHODS,
    ANY_PSI_VARIANTS,
    BASELINES,
    METHODS,
    VARIANTS,
    variants_help,
)
from swerve.systems.checks import ScenarioError, number
from swerve.systems.composition import OUTPUT_MAPS

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_CHECK_FAILED = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143
EXIT_HUNG_UP = 129
EXIT_SIGNALLED = {
    "interrupted": EXIT_INTERRUPTED,
    "terminated": EXIT_TERMINATED,
    "hung up": EXIT_HUNG_UP,
}
"""128 + the signal's number, as a shell reports a command the signal ended."""

WALL_BUDGET_S = {
    "simulate": 300.0,
    "paper": 900.0,
    "graph": 120.0,
    "limits": 1800.0,
    "sweep": 3600.0,
    "fit": 600.0,
    "scenes": 7200.0,
    "bench": 7200.0,
}
"""s: the default wall-time budget of each command, post-processing included
(``--max-wall-s`` changes it)."""

FAILED_DIR = Path("results", "failed")
"""Where a failed run's traces go when no --traces file was given."""


class BadInput(Exception):
    """Input the command refuses before running anything."""


class Distinct(argparse.Action):
    """A list option (nargs="+") whose values must differ: a value given twice
    would be run and counted twice, so it is refused (exit 2, naming it)."""

    def __call__(self, parser, namespace, values, option_string=None):
        seen = set()
        for value in values:
            if value in seen:
                raise argparse.ArgumentError(
                    self, f"{value} is given twice; give each value at most once"
                )
            seen.add(value)
        setattr(namespace, self.dest, values)


def _bounded(key: str, *, low=None, low_open=True):
    """An argparse type for the number BOUNDS[key] accepts."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        try:
            return number(key, value, low=low, low_open=low_open)
        except ScenarioError as err:
            raise argparse.ArgumentTypeError(f"{text}: {err.accepted}") from None

    return parse


def _bounded_int(key: str):
    """An argparse type for a whole number BOUNDS[key] accepts."""
    check = _bounded(key, low_open=False)

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        check(text)
        return value

    return parse


def _add_draw_options(parser, flag: str, what: str, seed_note: str) -> None:
    """How many random problems a command draws, and their seed."""
    parser.add_argument(
        flag,
        type=_bounded_int("--count"),
        default=200,
        metavar="N",
        help=f"how many {what} (default: %(default)s)",
    )
    parser.add_argument(
        "--seed",
        type=_bounded_int("--seed"),
        default=0,
        metavar="S",
        help=f"the seed (default: %(default)s); {seed_note}",
    )


def _add_budget_option(parser, command: str) -> None:
    parser.add_argument(
        "--max-wall-s",
        type=_bounded("max_wall_s"),
        default=WALL_BUDGET_S[command],
        metavar="S",
        help="stop the command after S s of wall time, everything included (default: %(default)g)",
    )


SCENARIO_KEYS = "scenario_keys"
"""The parsed arguments' attribute that maps each option that replaces a
scenario-file value to that key (an option's dest -> (key, its flag))."""


def _scenario_option(parser, flag: str, key: str, **kwargs) -> None:
    """An option that replaces the scenario file's ``key``: registered on the
    parser, so that every command applies it the same way, before any check."""
    action = parser.add_argument(flag, **kwargs)
    keys = dict(parser.get_default(SCENARIO_KEYS) or {})
    keys[action.dest] = (key, flag)
    parser.set_defaults(**{SCENARIO_KEYS: keys})


def _add_scenario_options(parser, *, variant: bool = True) -> None:
    parser.add_argument(
        "--scenario",
        metavar="FILE",
        help="a scenario file (TOML; see docs/scenario.md); the paper's experiment when absent; "
        "the options below replace its values",
    )
    parser.set_defaults(**{SCENARIO_KEYS: {}})
    if variant:
        _scenario_option(
            parser,
            "--variant",
            "control.variant",
            choices=METHODS,
            help=f"{variants_help()} (default: the scenario's; full for the paper)",
        )
    _scenario_option(
        parser,
        "--vmax",
        "control.vmax",
        type=_bounded("control.vmax"),
        metavar="V",
        help="joint-rate bound V_max of (19), rad/s (paper: 5)",
    )
    _scenario_option(
        parser,
        "--gamma",
        "control.gamma",
        type=_bounded("control.gamma", low=0, low_open=False),
        nargs=2,
        metavar=("G1", "G2"),
        help="gamma1 gamma2 of (30)-(31), >= 0 (paper: 10 5)",
    )
    _scenario_option(
        parser,
        "--duration",
        "duration",
        type=_bounded("duration"),
        metavar="T",
        help="simulated time, s (paper: 6)",
    )
    _scenario_option(
        parser,
        "--control-period",
        "control.period",
        type=_bounded("control.period"),
        metavar="T",
        help=(
            "run the controller as a digital one, sampled every T s with a zero-order hold on "
            "the torque (e.g. 0.001); continuous-time when absent"
        ),
    )


def scenario_overrides(args) -> dict:
    """The scenario-file keys the options given replace: key -> (value, flag)."""
    overrides = {}
    for dest, (key, flag) in (getattr(args, SCENARIO_KEYS, None) or {}).items():
        value = getattr(args, dest, None)
        if value is not None:
            overrides[key] = (tuple(value) if isinstance(value, list) else value, flag)
    return overrides


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swerve",
        description=(
            "Online obstacle avoidance for manipulators with joint-rate constraints (the paper's "
            "2-link arm, or any arm of revolute joints): the "
            "control system of 'Obstacle Avoidance of Manipulators with Rate Constraints' "
            "as a Drake diagram."
        ),
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (add_parser, _) in COMMANDS.items():
        add_parser(commands)
        commands.choices[name].set_defaults(command=name)
    return parser


def _scenario(args, *, runs_variant: bool = True):
    """The scenario the options describe, every option's value in place of
    the file's before any check; with ``runs_variant``, checked with the
    models for the scenario's variant. Raises BadInput naming where a refused
    value came from (the option, or the file)."""
    from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario, source_of
    from swerve.diagrams.swerve_diagram import check_scenario

    overrides = scenario_overrides(args)
    path = getattr(args, "scenario", None)
    try:
        scenario = load_scenario(path, overrides)
    except ScenarioFileError as err:
        raise BadInput(str(err)) from None
    try:
        check_scenario(scenario, variant=runs_variant)
    except ScenarioError as err:
        raise BadInput(f"{source_of(err, path, overrides)}: {err}") from None
    return scenario


def _add_arm_options(parser) -> None:
    """Which arm a command draws random problems for: a shipped one by name,
    or a scenario file's arm (and its obstacles' kind)."""
    from swerve.analysis.arm_problems import ARM_NAMES

    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--arm",
        choices=ARM_NAMES,
        help="a shipped arm (default: two_link, the paper's; panda needs the robots extra). "
        "For the paper's arm a problem is one cylinder; for three_link and spatial_arm a "
        "sphere at the tip of a stretched arm, for panda a sphere on its forearm "
        "(panda_link5) near home, and for NAME_links a sphere centred anywhere along the "
        "arm's links; the reference passes through the pose that touches it",
    )
    group.add_argument(
        "--scenario",
        dest="arm_scenario",  # only its [arm] is read: no option replaces its other keys
        metavar="FILE",
        help="a scenario file whose arm the problems are drawn for (its obstacles, regions "
        "and reference are drawn anew)",
    )


def _arm_base(args):
    """The base scenario of --arm or --scenario; None for the paper's arm."""
    from swerve.analysis.arm_problems import arm_of_file, arm_scenario
    from swerve.diagrams.scenario_file import ScenarioFileError

    if args.arm_scenario is not None:
        try:
            return arm_of_file(args.arm_scenario)  # only its [arm]: the rest is drawn
        except ScenarioFileError as err:
            raise BadInput(str(err)) from None
        except (ScenarioError, TypeError) as err:
            raise BadInput(f"{args.arm_scenario}: {err}") from None
    if args.arm in (None, "two_link"):
        return None
    try:
        return arm_scenario(args.arm)
    except ScenarioError as err:
        raise BadInput(f"--arm {args.arm}: {err}") from None


def _choices_for(args, option: str, given, default, supported, why: str) -> list:
    """An option's list for the arm: ``given`` checked against ``supported``,
    or ``default`` filtered to it."""
    if given is None:
        return [v for v in default if v in supported]
    refused = [v for v in given if v not in supported]
    if refused:
        raise BadInput(f"{option} {refused[0]}: {why}; use {', '.join(supported)}")
    return list(given)


def _failed_dir() -> Path:
    """results/failed under the current folder or, when the current one takes
    no files, a folder of the system's temporary folder only this user can
    enter (swerve.output.private_folder: never one a link planted there by
    someone else points elsewhere). Raises OSError when neither can be made."""
    from swerve.output import OutputRefused, WriteFailed, check_writable_folder, private_folder

    try:
        FAILED_DIR.mkdir(parents=True, exist_ok=True)
        check_writable_folder(FAILED_DIR, str(FAILED_DIR))
        return FAILED_DIR
    except (OSError, OutputRefused, WriteFailed):
        return private_folder(tempfile.gettempdir(), "swerve-failed")


def save_failed_traces(result, label: str, command: str) -> Path | None:
    """Keeps a failed run's traces: a new, uniquely named CSV in results/failed
    (see _failed_dir), its name made of the time, ``label`` (reduced to
    letters, digits, ``.``, ``_`` and ``-``) and the pid."""
    import re

    from swerve.analysis.report import write_traces_csv
    from swerve.output import OutputRefused, WriteFailed, unique_file

    stamp = time.strftime("%Y%m%d-%H%M%S")
    label = re.sub(r"[^A-Za-z0-9._-]+", "_", str(label)).strip("._-")[:80] or "run"
    try:
        path = unique_file(
            _failed_dir(),
            f"{stamp}-{label}-{os.getpid()}",
            ".csv",
            lambda tmp: write_traces_csv(tmp, result),
        )
    except (OSError, OutputRefused, WriteFailed) as err:
        print(f"swerve {command}: the failed run's traces were not kept: {err}", file=sys.stderr)
        return None
    print(f"swerve {command}: traces written to {path}", file=sys.stderr)
    return path


def _simulate_parser(commands) -> None:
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
    _add_scenario_options(parser)
    _add_budget_option(parser, "simulate")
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


def _simulate(args) -> int:
    from swerve.analysis.report import trace_columns, write_traces_csv
    from swerve.diagrams.run import SimulationError, simulate
    from swerve.output import check_new_file, output_lock, write_file

    traces_path = None
    if args.traces is not None:
        traces_path = check_new_file(
            args.traces, force=args.force, what=f"--traces {args.traces}", suffixes=(".csv",)
        )
    scenario = _scenario(args)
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


def _paper_parser(commands) -> None:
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
    _add_scenario_options(parser, variant=False)
    _add_budget_option(parser, "paper")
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


def _paper(args) -> int:
    from swerve.analysis.report import write_paper_report
    from swerve.diagrams.run import SimulationError
    from swerve.output import check_report_folder

    out = check_report_folder(
        args.out, force=args.force, what=f"--out {args.out}", protect=_inputs(args)
    )
    scenario = _scenario(args, runs_variant=False)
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


def _inputs(args) -> list:
    """The files a command reads, which --force must never replace."""
    from swerve.diagrams.scenario_file import ScenarioFileError, read_toml, resolve_urdf

    inputs = []
    if getattr(args, "scenario", None):
        inputs.append(args.scenario)
        try:  # the arm's model, as the file names it; not the whole scenario (its fit)
            arm = read_toml(args.scenario).get("arm", {})
            url = resolve_urdf(arm.get("urdf"), Path(args.scenario).parent) if "urdf" in arm else ""
            if url and "://" not in url:
                inputs.append(url)
        except (ScenarioFileError, ScenarioError, AttributeError):
            pass  # reported by _scenario
    return inputs


def _graph_parser(commands) -> None:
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
    _add_scenario_options(parser)
    parser.add_argument(
        "--max-depth",
        type=_bounded_int("--max-depth"),
        default=1,
        metavar="N",
        help="how deep to draw nested diagrams (default: %(default)s)",
    )
    parser.add_argument("--force", action="store_true", help="replace FILE if it exists")
    _add_budget_option(parser, "graph")


def _graph(args) -> int:
    from swerve.analysis.graph import FORMATS, write_diagram_graph
    from swerve.output import check_new_file

    out = args.out
    if str(out) and Path(out).suffix.lstrip(".").lower() not in FORMATS:
        raise BadInput(
            f"--out {args.out}: the suffix must be one of {', '.join('.' + f for f in FORMATS)}"
        )
    out = check_new_file(out, force=args.force, what=f"--out {args.out}")
    scenario = _scenario(args)
    write_diagram_graph(out, scenario, max_depth=args.max_depth, force=args.force)
    print(out)
    return 0


def _limits_parser(commands) -> None:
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
    _add_budget_option(parser, "limits")


def _limits(args) -> int:
    from swerve.analysis.limits import limits_markdown, run_limits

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


def _sweep_parser(commands) -> None:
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
        type=_bounded("control.vmax"),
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
        type=_bounded_int("--random"),
        metavar="N",
        help="how many random references (default: 10)",
    )
    parser.add_argument(
        "--seed", type=_bounded_int("--seed"), metavar="S", help="their seed (default: 0)"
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
    _add_budget_option(parser, "sweep")


def _sweep(args) -> int:
    import dataclasses

    from swerve.analysis.sweep import grid_from_dict, run_sweep, sweep_markdown, write_sweep
    from swerve.diagrams.scenario_file import ScenarioFileError, read_toml
    from swerve.output import check_report_folder, output_lock

    out = check_report_folder(
        args.out, force=args.force, what=f"--out {args.out}", protect=_inputs(args)
    )
    base = _scenario(args, runs_variant=False)
    if base.num_joints != 2:
        raise BadInput(
            f"--scenario {args.scenario}: swerve sweep runs the paper's references on an arm of "
            f"two joints, and this arm has {base.num_joints}; `swerve bench --scenario` draws "
            "random problems for any arm"
        )
    try:
        grid = (
            grid_from_dict(read_toml(args.grid, "grid file"), "") if args.grid is not None else None
        )
    except ScenarioFileError as err:
        raise BadInput(str(err)) from None
    except ScenarioError as err:
        raise BadInput(f"{args.grid}: {err}") from None
    from swerve.analysis.sweep import SweepGrid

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


def _fit_parser(commands) -> None:
    parser = commands.add_parser(
        "fit",
        help="fit the joint-space region to the scenario's geometry; print it as TOML",
        description=(
            "Pose the arm on a grid over the joint-space torus, measure the clearance with the "
            "scenario's SceneGraph geometry, and fit S1 (the minimum-area ellipse around the "
            "colliding configurations, grown by one grid cell) and k (the largest k <= 2 with "
            "S2 inside its 2 pi square and the start and goal outside S2). Prints a [region] "
            "table ready to paste, with the coverage, the area, the free share inside S1, k and "
            "what bound k. For an arm of more than two joints the fit samples the joints' box "
            "(the box fit) or a plane through each colliding stretch of the reference (the "
            'plane fit, region.fit = "plane"; region.fit = true takes the box fit where it '
            "serves, else the plane fit), and says which it used and its figures."
        ),
    )
    parser.add_argument(
        "--scenario",
        metavar="FILE",
        help="the scenario (default: the paper's); the options below replace its values",
    )
    parser.set_defaults(**{SCENARIO_KEYS: {}})
    _scenario_option(
        parser,
        "--grid",
        "region.grid",
        type=_bounded_int("region.grid"),
        metavar="N",
        help="the torus sampled N x N (default: the scenario's region.grid, 400)",
    )
    _scenario_option(
        parser,
        "--margin",
        "region.margin",
        type=_bounded("region.margin", low=0, low_open=False),
        metavar="M",
        help="count configurations closer than M m to the obstacle as colliding (default: the "
        "scenario's region.margin, 0)",
    )
    parser.add_argument(
        "--verify",
        type=_bounded_int("region.grid"),
        metavar="N",
        help="also measure, on an independent N x N grid, the share of colliding configurations "
        "the fitted S1 and the scenario's own S1 cover",
    )
    parser.add_argument("--out", metavar="FILE.toml", help="also write the [region] table there")
    parser.add_argument("--force", action="store_true", help="replace FILE.toml if Swerve wrote it")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    _add_budget_option(parser, "fit")


def _fitted_k(path, scenario) -> float | None:
    """The k a scenario file gives its fitted regions ([region] fit with k),
    or None: `swerve fit` fits as the file's load did."""
    if path is None or not scenario.fit.fit:
        return None
    from swerve.diagrams.scenario_file import read_toml

    region = read_toml(path).get("region", {})
    return region.get("k") if isinstance(region, dict) else None


def _fit(args) -> int:
    from swerve.diagrams.region_fit import coverage, fit_regions, regions_toml
    from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario
    from swerve.output import check_new_file, write_file

    out = None
    if args.out is not None:
        out = check_new_file(
            args.out, force=args.force, what=f"--out {args.out}", suffixes=(".toml",)
        )
    if args.grid is not None and _joints_of_file(args.scenario) != 2:
        raise BadInput(
            f"--grid {args.grid}: the N x N grid is the torus of an arm of two joints, and this "
            "arm has more: a fit of n joints draws Sobol poses instead; set [region] "
            "fit_samples (and fit_seed) in the scenario"
        )
    try:
        scenario = load_scenario(args.scenario, scenario_overrides(args))
    except ScenarioFileError as err:
        raise BadInput(str(err)) from None
    try:
        mode = scenario.fit.fit if isinstance(scenario.fit.fit, str) else True
        fits = fit_regions(
            scenario,
            grid=scenario.fit.grid,
            margin=scenario.fit.margin,
            k=_fitted_k(args.scenario, scenario),
            mode=mode,
        )
    except ScenarioError as err:
        where = f"{args.scenario}: " if args.scenario else ""
        raise BadInput(f"{where}{err}") from None
    dicts = [f.as_dict() for f in fits]
    notes = ""
    for i, (fit, d) in enumerate(zip(fits, dicts, strict=True)):
        which = (
            f"region {i} (obstacles {', '.join(map(str, d['obstacles']))}): "
            if len(fits) > 1
            else ""
        )
        notes += fit.notes(which)
    # One region: its figures as one JSON object (as before); several: {"regions": [...]}.
    d = dicts[0] if len(dicts) == 1 else {"regions": dicts}
    if args.verify is not None and scenario.num_joints != 2:
        raise BadInput(
            f"--verify {args.verify}: a grid is for two joints; the fit of "
            f"{scenario.num_joints} joints reports its own bound, on an independent sample"
        )
    if args.verify is not None:
        d["verify_grid"] = args.verify
        d["verify_coverage"] = coverage(scenario, [f.region for f in fits], grid=args.verify)
        d["verify_coverage_own_region"] = coverage(scenario, grid=args.verify)
        notes += (
            f"# on an independent {args.verify} x {args.verify} grid: the fitted S1 "
            f"{'covers' if len(fits) == 1 else 'cover'} "
            f"{100 * d['verify_coverage']:.2f} %, the scenario's own S1 "
            f"{100 * d['verify_coverage_own_region']:.2f} %.\n"
        )
    text = notes + regions_toml(fits)
    if out is not None:
        write_file(out, lambda tmp: tmp.write_text(text), force=args.force, what=f"--out {out}")
    print(json.dumps(d) if args.json else text, end="" if not args.json else "\n")
    return 0


def _joints_of_file(path) -> int:
    """The joints a scenario file's reference moves, read without loading it
    (a file with fit = true is fitted as it loads); 2 where it does not say."""
    from swerve.diagrams.scenario_file import ScenarioFileError, read_toml

    if path is None:
        return 2
    try:
        waypoints = read_toml(path).get("reference", {}).get("waypoints")
        return len(waypoints[0]) if isinstance(waypoints[0], list) else 2
    except (ScenarioFileError, AttributeError, TypeError, IndexError, KeyError):
        return 2  # load_scenario says what is wrong with it


def _scenes_parser(commands) -> None:
    parser = commands.add_parser(
        "scenes",
        help="run random scenes of several cylinders (seeded); print the table, write CSV",
        description=(
            "Draw COUNT random scenes of 2 or 3 cylinders (--obstacles) with their regions "
            "fitted from the geometry and a random reference that crosses an S1 "
            "(swerve.analysis.scenes gives the ranges), refuse the scenes whose regions cannot "
            "be kept apart, run the others with each variant and output map, and write into "
            "DIR: scenes.csv (one row per run), scenes.md (collisions, peak rate / V_max, the "
            "share settled within 0.05 rad, the share refused) and scene-NNN.toml, each a "
            "scenario file that `swerve simulate --scenario` reruns."
        ),
    )
    _add_draw_options(parser, "--count", "scenes", "scene i of seed S is the same in any run")
    parser.add_argument(
        "--obstacles",
        type=_bounded_int("--obstacles"),
        nargs="+",
        action=Distinct,
        default=[2, 3],
        metavar="N",
        help="the numbers of cylinders a scene draws from, each at most once (default: 2 3)",
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        action=Distinct,
        choices=(*ANY_PSI_VARIANTS, *BASELINES),
        default=["governed"],
        help="which variants, each at most once (default: governed; full needs one region)",
    )
    parser.add_argument(
        "--output-maps",
        nargs="+",
        action=Distinct,
        choices=OUTPUT_MAPS,
        help="psi's output maps P to run, each at most once (default: polar; identity for an "
        "arm of other than two joints)",
    )
    _add_arm_options(parser)
    parser.add_argument(
        "--grid",
        type=_bounded_int("region.grid"),
        default=200,
        metavar="N",
        help="the fit's grid (default: %(default)s)",
    )
    parser.add_argument(
        "--out",
        default="results/scenes",
        metavar="DIR",
        help="output folder (default: %(default)s)",
    )
    parser.add_argument("--force", action="store_true", help="replace DIR if Swerve wrote it")
    _add_budget_option(parser, "scenes")


def _scenes(args) -> int:
    from swerve.analysis.scenes import run_scenes, scenes_markdown, summarize_scenes, write_scenes
    from swerve.output import check_report_folder, output_lock

    base = _arm_base(args)
    planar = base is None or base.num_joints == 2
    maps = _choices_for(
        args, "--output-maps", args.output_maps, ["polar" if planar else "identity"],
        OUTPUT_MAPS if planar else ("identity",), "the polar map is for two joints",
    )  # fmt: skip
    out = check_report_folder(args.out, force=args.force, what=f"--out {args.out}")
    with output_lock(out, f"--out {out}"):
        scenes, rows = run_scenes(
            args.count,
            args.seed,
            tuple(args.obstacles),
            tuple(args.variants),
            tuple(maps),
            grid=args.grid,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
            base=base,
        )
        write_scenes(out, scenes, rows, force=args.force)
    print(scenes_markdown(summarize_scenes(rows)))
    print(f"swerve scenes: wrote {out}/scenes.csv, scenes.md and the scene files", file=sys.stderr)
    return 0


def _save_bench_rows(rows) -> Path:
    """The bench's rows as CSV in a new, uniquely named file of results/failed
    (_failed_dir), as a failed run's traces are kept."""
    from swerve.analysis.bench import write_csv
    from swerve.output import unique_file

    stamp = time.strftime("%Y%m%d-%H%M%S")
    return unique_file(
        _failed_dir(), f"{stamp}-bench-{os.getpid()}", ".csv", lambda tmp: write_csv(tmp, rows)
    )


def _bench_parser(commands) -> None:
    parser = commands.add_parser(
        "bench",
        help="run every method on random problems, on Dask; write the table and figures",
        description=(
            "Draw N single-obstacle problems (seeded; swerve.analysis.bench; --arm says what "
            "is drawn for each arm), run every method "
            "on every problem on a Dask cluster (a LocalCluster of P worker processes, or "
            "--scheduler ADDRESS), and write into DIR: bench.csv (one row per run), summary.md "
            "and summary.csv (each method's success rate with its 95 % interval, collisions, "
            "clearance, peak rate / V_max, settle time; and how many draws each problem took, "
            "the refused ones counted by reason, also in refusals.csv), bench.png and "
            "problem-NNN.toml, each a scenario file that `swerve simulate --scenario` reruns. "
            "A worker that dies has its runs retried; the table is complete or nothing is written."
        ),
    )
    _add_draw_options(
        parser, "--problems", "problems", "the same seed gives the same problems and table"
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        action=Distinct,
        choices=METHODS,
        help="which methods, each at most once (default: every one the arm runs; full needs "
        "two joints)",
    )
    _add_arm_options(parser)
    parser.add_argument(
        "--workers",
        type=_bounded_int("--workers"),
        metavar="P",
        help="worker processes of the local cluster (default: the cores)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="join an existing Dask cluster instead: its scheduler's address, tcp://HOST:PORT "
        "(or tls://, ws://, wss://; e.g. tcp://10.0.0.1:8786), which must answer Dask's "
        "handshake within 10 s (swerve.analysis.bench.SCHEDULER_TIMEOUT_S)",
    )
    parser.add_argument(
        "--out", default="results/bench", metavar="DIR", help="output folder (default: %(default)s)"
    )
    parser.add_argument("--force", action="store_true", help="replace DIR if Swerve wrote it")
    _add_budget_option(parser, "bench")


def _cluster_failures() -> tuple:
    """What dask.distributed raises when its workers, not a run, fail: a task
    whose workers died more than its retries allow, a cancelled future (a
    worker without Swerve installed, a scheduler that went away)."""
    from distributed import KilledWorker
    from distributed.client import FutureCancelledError

    return (KilledWorker, FutureCancelledError)


def _bench(args) -> int:
    from swerve.analysis.bench import (
        SchedulerError,
        bench_markdown,
        check_scheduler_address,
        draws_markdown,
        summarize_bench,
        write_bench,
    )
    from swerve.output import check_report_folder, output_lock

    scheduler = args.scheduler
    if scheduler is not None:
        try:
            scheduler = check_scheduler_address(scheduler)
        except ValueError as err:
            raise BadInput(f"--scheduler {args.scheduler!r}: {err}") from None
    base = _arm_base(args)
    supported = METHODS if base is None or base.num_joints == 2 else ANY_ARM_METHODS
    args.methods = _choices_for(
        args, "--methods", args.methods, METHODS, supported,
        "full (the paper's feedback scales) is defined for two joints",
    )  # fmt: skip
    out = check_report_folder(args.out, force=args.force, what=f"--out {args.out}")
    with output_lock(out, f"--out {out}"):
        try:
            drawn, rows, draws = _bench_on_cluster(args, scheduler, base)
        except SchedulerError as err:
            print(f"swerve bench: error: {err}; nothing run or written", file=sys.stderr)
            return EXIT_RUN_FAILED
        except _cluster_failures() as err:  # the cluster's workers, not Swerve
            print(
                f"swerve bench: error: the cluster lost the runs ({type(err).__name__}: {err}); "
                "nothing written",
                file=sys.stderr,
            )
            return EXIT_RUN_FAILED
        try:
            write_bench(out, drawn, rows, force=args.force, draws=draws)
        except Exception:
            # The runs took long: keep them whole even when the report fails.
            try:
                saved = _save_bench_rows(rows)
                print(f"swerve bench: the runs are kept in {saved}", file=sys.stderr)
            except Exception as err:  # the report's error is the one to tell
                print(f"swerve bench: the runs could not be kept either: {err}", file=sys.stderr)
            raise
    print(bench_markdown(summarize_bench(rows)))
    print("\n" + draws_markdown(draws))
    print(
        f"swerve bench: wrote {out}/bench.csv, summary.md, refusals.csv, bench.png and the "
        "problems",
        file=sys.stderr,
    )
    return 0


def _bench_on_cluster(args, scheduler, base=None):
    """The problems drawn and the runs' rows, on the cluster (a local one, or
    the scheduler's), with the progress and timing lines on stderr."""
    from swerve.analysis.bench import (
        SchedulerError,
        bench_client,
        parallel_efficiency,
        problems,
        run_bench,
    )

    progress_open = False  # the progress line, drawn with \r, awaits its newline

    def progress(line: str) -> None:
        nonlocal progress_open
        progress_open = True
        print(f"\r{line}", end="", file=sys.stderr, flush=True)

    try:
        with bench_client(args.workers, scheduler) as client:
            workers = len(client.scheduler_info()["workers"])
            if workers == 0:  # its tasks would wait for a worker until the budget ends
                raise SchedulerError(
                    f"the Dask scheduler at {scheduler} has no workers: start some "
                    f"(`dask worker {scheduler}`) and run again"
                )
            plural = "" if workers == 1 else "s"
            print(
                f"drawing {args.problems} problems (seed {args.seed}) on {workers} Dask "
                f"worker{plural}",
                file=sys.stderr,
                flush=True,
            )
            started = time.perf_counter()
            draws: list = []
            drawn = problems(args.problems, args.seed, client=client, base=base, draws=draws)
            runs_started = time.perf_counter()
            rows = run_bench(drawn, tuple(args.methods), client, progress=progress)
            print(file=sys.stderr)
            progress_open = False
    except BaseException:
        if progress_open:  # the last line (Ctrl-C's, an error's) on a line of its own
            print(file=sys.stderr, flush=True)
        raise
    total, runs_wall = time.perf_counter() - started, time.perf_counter() - runs_started
    busy = parallel_efficiency(rows, workers, runs_wall)
    print(
        f"swerve bench: {total:.0f} s on {workers} worker{plural} (drawing the problems "
        f"{total - runs_wall:.0f} s, the {len(rows)} runs {runs_wall:.0f} s, the workers busy "
        f"{100 * busy:.0f} % of it)",
        file=sys.stderr,
    )
    return drawn, rows, draws


COMMANDS = {
    "simulate": (_simulate_parser, _simulate),
    "paper": (_paper_parser, _paper),
    "graph": (_graph_parser, _graph),
    "limits": (_limits_parser, _limits),
    "sweep": (_sweep_parser, _sweep),
    "scenes": (_scenes_parser, _scenes),
    "bench": (_bench_parser, _bench),
    "fit": (_fit_parser, _fit),
}
"""Each command: the function that adds its parser, and its handler."""


@contextlib.contextmanager
def one_line_warnings(name: str):
    """Python warnings said as one line each, ``NAME: warning: ...`` (a
    ModelWarning is Swerve's words for what Drake said of the model), not
    Python's two lines of file, line number and source."""

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        print(f"{name}: warning: {text}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def _matplotlib_folder() -> None:
    """Points matplotlib at a private temporary folder (MPLCONFIGDIR, removed
    at exit) where its own config or cache folder cannot be written (a
    read-only XDG_CACHE_HOME, say): it would print two warning lines at every
    start, and make such a folder itself."""
    import atexit
    import shutil

    if os.environ.get("MPLCONFIGDIR") or "matplotlib" in sys.modules:
        return
    home = os.path.expanduser("~")
    folders = [
        os.path.join(
            os.environ.get("XDG_CONFIG_HOME") or os.path.join(home, ".config"), "matplotlib"
        ),
        os.path.join(
            os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache"), "matplotlib"
        ),
    ]
    for folder in folders:
        try:
            os.makedirs(folder, exist_ok=True)
            if os.path.isdir(folder) and os.access(folder, os.W_OK):
                continue
        except OSError:
            pass
        private = tempfile.mkdtemp(prefix="swerve-matplotlib-")
        atexit.register(shutil.rmtree, private, ignore_errors=True)
        os.environ["MPLCONFIGDIR"] = private
        return


def main(argv=None) -> int:
    _matplotlib_folder()
    args = _build_parser().parse_args(argv)
    from swerve.diagrams import budget
    from swerve.output import OutputRefused, WriteFailed

    name = f"swerve {args.command}"

    def interrupted(kind: str) -> int:
        print(f"{name}: {kind}, nothing written", file=sys.stderr)
        return EXIT_SIGNALLED[kind]

    try:
        with (
            budget.handle_signals(),
            budget.wall_budget(args.max_wall_s),
            one_line_warnings(name),
        ):
            return COMMANDS[args.command][1](args)
    except KeyboardInterrupt:
        return interrupted("interrupted")
    except SystemExit as err:
        if not isinstance(err.code, str):  # argparse's, and sys.exit's
            raise
        # A C++ assertion of Drake's (pydrake raises it as a SystemExit with its
        # text): a defect, said in one line without its build paths.
        from swerve.diagrams.drake_messages import plain

        print(
            f"{name}: internal error: Drake stopped: {plain(err.code)} (nothing written; "
            "please report it)",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILED
    except budget.Terminated:
        return interrupted(budget.signalled() or "terminated")
    except Exception as err:
        if budget.signalled():  # an error that a signal caused (see budget.signalled)
            return interrupted(budget.signalled())
        if isinstance(err, (BadInput, OutputRefused, ScenarioError)):
            print(f"{name}: error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if isinstance(err, WriteFailed):
            print(f"{name}: error: {err}", file=sys.stderr)
            return EXIT_RUN_FAILED
        if isinstance(err, budget.WallTimeExceeded):
            print(f"{name}: {err} (--max-wall-s); nothing written", file=sys.stderr)
            return EXIT_RUN_FAILED
        if os.environ.get("SWERVE_DEBUG"):  # a defect: one line, not a traceback
            raise
        print(
            f"{name}: internal error: {type(err).__name__}: {err} (nothing written; "
            "SWERVE_DEBUG=1 shows the traceback; please report it)",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILED


if __name__ == "__main__":
    sys.exit(main())
