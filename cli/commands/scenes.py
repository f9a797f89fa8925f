"""``swerve scenes``: random scenes of several obstacles, run with each variant and output map."""

from __future__ import annotations

import sys

from swerve.commands.inputs import arm_base, choices_for
from swerve.commands.options import (
    Distinct,
    add_arm_options,
    add_budget_option,
    add_draw_options,
    bounded_int,
)
from swerve.diagrams.variants import ANY_PSI_VARIANTS, BASELINES, output_maps_for
from swerve.systems.composition import OUTPUT_MAPS


def add_parser(commands) -> None:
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
    add_draw_options(parser, "--count", "scenes", "scene i of seed S is the same in any run")
    parser.add_argument(
        "--obstacles",
        type=bounded_int("--obstacles"),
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
    add_arm_options(parser)
    parser.add_argument(
        "--grid",
        type=bounded_int("region.grid"),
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
    add_budget_option(parser, "scenes")


def run(args) -> int:
    from swerve.analysis.output import check_report_folder, output_lock
    from swerve.analysis.scenes import run_scenes, scenes_markdown, summarize_scenes, write_scenes

    base = arm_base(args)
    supported = output_maps_for(base)  # its default first
    maps = choices_for(
        args, "--output-maps", args.output_maps, supported[:1], supported,
        "the polar map is for two joints",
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
