"""``swerve fit``: the joint-space regions fitted to the scenario's geometry, as TOML."""

from __future__ import annotations

import json

from swerve.commands import BadInput
from swerve.commands.options import (
    SCENARIO_KEYS,
    add_budget_option,
    bounded,
    bounded_int,
    scenario_option,
    scenario_overrides,
)
from swerve.systems.checks import ScenarioError


def add_parser(commands) -> None:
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
    scenario_option(
        parser,
        "--grid",
        "region.grid",
        type=bounded_int("region.grid"),
        metavar="N",
        help="the torus sampled N x N (default: the scenario's region.grid, 400)",
    )
    scenario_option(
        parser,
        "--margin",
        "region.margin",
        type=bounded("region.margin", low=0, low_open=False),
        metavar="M",
        help="count configurations closer than M m to the obstacle as colliding (default: the "
        "scenario's region.margin, 0)",
    )
    parser.add_argument(
        "--verify",
        type=bounded_int("region.grid"),
        metavar="N",
        help="also measure, on an independent N x N grid, the share of colliding configurations "
        "the fitted S1 and the scenario's own S1 cover",
    )
    parser.add_argument("--out", metavar="FILE.toml", help="also write the [region] table there")
    parser.add_argument("--force", action="store_true", help="replace FILE.toml if Swerve wrote it")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    add_budget_option(parser, "fit")


def run(args) -> int:
    from swerve.analysis.output import check_new_file, write_file
    from swerve.diagrams.region_fit import regions_toml, torus_fit_applies

    out = None
    if args.out is not None:
        out = check_new_file(
            args.out, force=args.force, what=f"--out {args.out}", suffixes=(".toml",)
        )
    if args.grid is not None and not torus_fit_applies(_joints_of_file(args.scenario)):
        raise BadInput(
            f"--grid {args.grid}: the N x N grid is the torus of an arm of two joints, and this "
            "arm has more: a fit of n joints draws Sobol poses instead; set [region] "
            "fit_samples (and fit_seed) in the scenario"
        )
    scenario, fits = _fitted(args)
    notes, d = _figures(fits)
    if args.verify is not None and not torus_fit_applies(scenario):
        raise BadInput(
            f"--verify {args.verify}: a grid is for two joints; the fit of "
            f"{scenario.num_joints} joints reports its own bound, on an independent sample"
        )
    if args.verify is not None:
        notes += _verified(scenario, fits, args.verify, d)
    text = notes + regions_toml(fits)
    if out is not None:
        write_file(out, lambda tmp: tmp.write_text(text), force=args.force, what=f"--out {out}")
    print(json.dumps(d) if args.json else text, end="" if not args.json else "\n")
    return 0


def _fitted(args):
    """The scenario the options describe, loaded, and its fitted regions."""
    from swerve.diagrams.fitting import fit_regions
    from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario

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
    return scenario, fits


def _figures(fits) -> tuple[str, dict]:
    """The fits' notes (the comment lines above the TOML) and their figures
    for --json."""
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
    return notes, d


def _verified(scenario, fits, grid: int, d: dict) -> str:
    """--verify: the coverage of the fitted S1 and of the scenario's own on an
    independent grid x grid sampling, added to ``d``; the note that says them."""
    from swerve.diagrams.region_fit import coverage

    d["verify_grid"] = grid
    d["verify_coverage"] = coverage(scenario, [f.region for f in fits], grid=grid)
    ellipses = all(r.ellipse is not None for r in scenario.regions)
    d["verify_coverage_own_region"] = coverage(scenario, grid=grid) if ellipses else None
    own = (
        f"the scenario's own S1 {100 * d['verify_coverage_own_region']:.2f} %"
        if ellipses
        else "the scenario's own region is not an ellipse (the box check measures it)"
    )
    return (
        f"# on an independent {grid} x {grid} grid: the fitted S1 "
        f"{'covers' if len(fits) == 1 else 'cover'} "
        f"{100 * d['verify_coverage']:.2f} %, {own}.\n"
    )


def _fitted_k(path, scenario) -> float | None:
    """The k a scenario file gives its fitted regions ([region] fit with k),
    or None: `swerve fit` fits as the file's load did."""
    if path is None or not scenario.fit.fit:
        return None
    from swerve.diagrams.scenario_file import read_toml

    region = read_toml(path).get("region", {})
    return region.get("k") if isinstance(region, dict) else None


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
