"""The options the commands share, and the argparse types that check their values.

A value the scenario file also holds is registered with ``scenario_option``:
``scenario_overrides`` then gives every command the same replacements of the
file's values, applied before any check (swerve.commands.inputs.scenario_of).
"""

from __future__ import annotations

import argparse

from swerve.diagrams.variants import METHODS, variants_help
from swerve.systems.checks import ScenarioError, number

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


def bounded(key: str, *, low=None, low_open=True):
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


def bounded_int(key: str):
    """An argparse type for a whole number BOUNDS[key] accepts."""
    check = bounded(key, low_open=False)

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        check(text)
        return value

    return parse


def add_draw_options(parser, flag: str, what: str, seed_note: str) -> None:
    """How many random problems a command draws, and their seed."""
    parser.add_argument(
        flag,
        type=bounded_int("--count"),
        default=200,
        metavar="N",
        help=f"how many {what} (default: %(default)s)",
    )
    parser.add_argument(
        "--seed",
        type=bounded_int("--seed"),
        default=0,
        metavar="S",
        help=f"the seed (default: %(default)s); {seed_note}",
    )


def add_budget_option(parser, command: str) -> None:
    parser.add_argument(
        "--max-wall-s",
        type=bounded("max_wall_s"),
        default=WALL_BUDGET_S[command],
        metavar="S",
        help="stop the command after S s of wall time, everything included (default: %(default)g)",
    )


SCENARIO_KEYS = "scenario_keys"
"""The parsed arguments' attribute that maps each option that replaces a
scenario-file value to that key (an option's dest -> (key, its flag))."""


def scenario_option(parser, flag: str, key: str, **kwargs) -> None:
    """An option that replaces the scenario file's ``key``: registered on the
    parser, so that every command applies it the same way, before any check."""
    action = parser.add_argument(flag, **kwargs)
    keys = dict(parser.get_default(SCENARIO_KEYS) or {})
    keys[action.dest] = (key, flag)
    parser.set_defaults(**{SCENARIO_KEYS: keys})


def add_scenario_options(parser, *, variant: bool = True) -> None:
    parser.add_argument(
        "--scenario",
        metavar="FILE",
        help="a scenario file (TOML; see docs/scenario.md); the paper's experiment when absent; "
        "the options below replace its values",
    )
    parser.set_defaults(**{SCENARIO_KEYS: {}})
    if variant:
        scenario_option(
            parser,
            "--variant",
            "control.variant",
            choices=METHODS,
            help=f"{variants_help()} (default: the scenario's; full for the paper)",
        )
    scenario_option(
        parser,
        "--vmax",
        "control.vmax",
        type=bounded("control.vmax"),
        metavar="V",
        help="joint-rate bound V_max of (19), rad/s (paper: 5)",
    )
    scenario_option(
        parser,
        "--gamma",
        "control.gamma",
        type=bounded("control.gamma", low=0, low_open=False),
        nargs=2,
        metavar=("G1", "G2"),
        help="gamma1 gamma2 of (30)-(31), >= 0 (paper: 10 5)",
    )
    scenario_option(
        parser,
        "--duration",
        "duration",
        type=bounded("duration"),
        metavar="T",
        help="simulated time, s (paper: 6)",
    )
    scenario_option(
        parser,
        "--control-period",
        "control.period",
        type=bounded("control.period"),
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


def add_arm_options(parser) -> None:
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
