"""What the parsed options describe: the scenario, the arm that random
problems are drawn for, the choices an arm takes, and the files a command
reads. Each raises BadInput naming the option or the file a refused value
came from."""

from __future__ import annotations

from pathlib import Path

from swerve.commands import BadInput
from swerve.commands.options import scenario_overrides
from swerve.systems.checks import ScenarioError


def scenario_of(args, *, runs_variant: bool = True):
    """The scenario the options describe, every option's value in place of
    the file's before any check; with ``runs_variant``, checked with the
    models for the scenario's variant. Raises BadInput naming where a refused
    value came from (the option, or the file)."""
    from swerve.diagrams.fitting import check_scenario
    from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario, source_of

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


def arm_base(args):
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


def choices_for(args, option: str, given, default, supported, why: str) -> list:
    """An option's list for the arm: ``given`` checked against ``supported``,
    or ``default`` filtered to it."""
    if given is None:
        return [v for v in default if v in supported]
    refused = [v for v in given if v not in supported]
    if refused:
        raise BadInput(f"{option} {refused[0]}: {why}; use {', '.join(supported)}")
    return list(given)


def input_files(args) -> list:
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
            pass  # reported by scenario_of
    return inputs
