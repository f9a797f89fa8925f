"""``swerve paper``: the figures (the paper's, or an n-joint arm's), the diagram and a summary.

The folder is written whole or not at all: everything goes into a hidden
folder beside it, which replaces the target only at the end (and only with
``force`` when the target exists and is a report Swerve wrote; see
swerve.analysis.output).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np

from swerve.analysis import paper_figures, plots
from swerve.analysis.animation import write_animation
from swerve.analysis.graph import diagram_dot, render_dot
from swerve.analysis.joint_space import measure_joint_space_obstacle
from swerve.analysis.output import check_report_folder, output_lock, place_folder, temporary_folder
from swerve.analysis.run_files import (
    summary_markdown,
    trace_columns,
    write_summary_csv,
    write_traces_csv,
)
from swerve.diagrams import budget
from swerve.diagrams.fitting import fit_regions
from swerve.diagrams.run import SimulationResult, simulate
from swerve.diagrams.scenario import PAPER, Scenario, supported_variants
from swerve.diagrams.swerve_diagram import make_swerve_diagram
from swerve.diagrams.variants import CONTROLLERS
from swerve.systems.checks import ScenarioError
from swerve.systems.plane import is_plane_region

DEFAULT_OUT = Path("results/paper")


def _intro(runs, scenario: Scenario) -> list[str]:
    """The report's title and what was run: the paper's experiment, several
    elliptic regions of two joints, or any other arm and its regions."""
    if not scenario.polar:
        return _arm_intro(runs, scenario)
    if any(CONTROLLERS[variant].paper_scales for variant in runs):
        return [
            "# Swerve: the paper's experiment",
            "",
            f"Reference (38), V_max = {scenario.control.vmax:g} rad/s, (gamma1, gamma2) = "
            f"({scenario.control.gamma[0]:g}, {scenario.control.gamma[1]:g}), "
            f"{scenario.duration:g} s simulated, "
            "in the paper's three variants, none (no time scaling), feedforward (eta only) and "
            "full (eta and s1, s2), and Swerve's governed (eta and the rate-governed time scale, "
            "which knows V_max).",
        ]
    return [
        f"# Swerve: {len(scenario.obstacles)} obstacles, {len(scenario.regions)} regions",
        "",
        f"V_max = {scenario.control.vmax:g} rad/s, {scenario.duration:g} s simulated, psi = P o D "
        f"with one squeeze per region and the {scenario.output_map} output map P "
        f"(docs/reading.md, section 9), in the variants that work for any psi: "
        f"{', '.join(runs)}. The "
        "paper's feedback scales (full) are defined for one region only.",
    ]


_DIAGRAM = (
    "The control system (Figure 2) as a Drake diagram, {shown} variant, loggers left out "
    "([SVG]({svg}))."
)
_CLEARANCE = (
    "Clearance (the geometry query's signed distance) against time, each variant and the reference."
)

CAPTIONS = (
    ("diagram_png", _DIAGRAM, _DIAGRAM),
    (
        "fig4_joint_space",
        "Figure 4: S1, S2, the exact joint-space obstacle (geometry query) and the reference, "
        "in (theta1, theta2) and in (phi, r).",
        None,
    ),
    (
        "fig4_workspace",
        "Figure 4: the reference followed exactly, posed in the work space; red poses collide.",
        None,
    ),
    (
        "fig5_joint_rates",
        "Figure 5: joint rates against time, every variant, the V_max band.",
        "Joint rates against time, one panel per joint, every variant, the V_max band (as the "
        "paper's Figure 5).",
    ),
    (
        "fig6_joint_angles",
        "Figure 6: joint angles against time, with the reference and the avoidance trajectory.",
        "Joint angles against time, one panel per joint, with the reference theta_r and the "
        "{shown} run's deformed reference theta_d = psi^-1(x_ref) (as the paper's Figure 6).",
    ),
    (
        "fig7_phi_r",
        "Figure 7: the arm's path against the avoidance trajectory psi^-1(x_r) in (phi, r).",
        None,
    ),
    (
        "fig8_workspace",
        "Figure 8: arm snapshots of the {shown} variant in the work space, tip paths of the arm "
        "and of the avoidance trajectory.",
        None,
    ),
    (
        "joint_space_principal",
        None,
        "Joint space in the plane through theta0 spanned by S1's two largest principal axes "
        "(the labels give each axis's joint weights): S1 and S2 where the plane cuts them, in "
        "this plane also their shadows, so a path drawn outside the S1 ellipse stays outside "
        "S1; the reference, the deformed reference theta_d and each run's arm path, projected "
        "onto the plane.",
    ),
    (
        "joint_space_reference",
        None,
        "The same in the plane through theta0 that holds the reference (theta_r and theta_d lie "
        "in it when the reference moves along one straight segment): S1 and S2 where the plane "
        "cuts them; the arm paths, projected, may leave the plane.",
    ),
    (
        "workspace_3d",
        None,
        "The arm in the 3-D work space: snapshots of the {shown} run (its links' capsule centre "
        "lines, coloured by time), the tip path of every run and of theta_d, the obstacles as "
        "wireframes.",
    ),
    ("clearance", _CLEARANCE, _CLEARANCE),
    (
        "time_scales",
        "Time-scale factors s, s1, s2 against time.",
        "Time-scale factors: s (eta) of each variant, and the governed run's feedback time "
        "scale (one for every joint).",
    ),
    ("torques", "Joint torques against time.", "Joint torques against time, one panel per joint."),
)
"""(file key, caption where psi's output map is polar, caption otherwise) of
each figure, in the report's order; None where the report has no such figure."""


def _captions(files: dict[str, str], shown: str, polar: bool) -> list[tuple[str, str]]:
    """(file key, caption) of each figure the report has, in its order
    (CAPTIONS): the paper's figures where psi's output map is polar, an
    n-joint arm's joint space and 3-D work space otherwise, and the per-joint
    traces either way."""
    svg = files.get("diagram_svg", "")
    return [
        (key, (paper if polar else arm).format(shown=shown, svg=svg))
        for key, paper, arm in CAPTIONS
        if key in files and (paper if polar else arm) is not None
    ]


def _report_data(files: dict[str, str], runs, shown: str) -> list[str]:
    """The report's Data section: the traces files and the animation."""
    lines = ["## Data", ""]
    for variant in runs:
        lines.append(
            f"- [traces_{variant}.csv]({files['traces_' + variant]}): the {variant} run's "
            "traces, one column per signal, units in the header."
        )
    if "animation" in files:
        lines.append(
            f"- [{files['animation']}]({files['animation']}): a Meshcat replay of the {shown} "
            "variant; open it in a browser (works offline)."
        )
    return lines


def _arm_intro(runs, scenario: Scenario) -> list[str]:
    """_intro of an arm that is not the paper's kind (n joints, or ellipsoid
    regions), and its regions."""
    from swerve.systems.ellipsoid import semi_axes

    n, obstacles, regions = scenario.num_joints, len(scenario.obstacles), len(scenario.regions)
    if any(is_plane_region(r) for r in scenario.regions):
        how = "of rank 2 in planes through the reference's colliding stretches " + (
            "(the plane fit)" if scenario.fit.fit else "(as given)"
        )
    else:
        how = "fitted to the geometry from sampled poses" if scenario.fit.fit else "as given"
    lines = [
        f"# Swerve: an arm of {n} joints, {obstacles} obstacle{'s' * (obstacles > 1)}, "
        f"{regions} region{'s' * (regions > 1)}",
        "",
        f"Arm {scenario.arm.urdf}, V_max = {scenario.control.vmax:g} rad/s, "
        f"{scenario.duration:g} s simulated, psi = D with one ellipsoid squeeze per region and "
        "the identity output map (docs/reading.md, section 11), the regions "
        f"{how}, in the variants that work for any arm: {', '.join(runs)}. The paper's "
        "feedback time scales (full) need its polar map, defined for one elliptic region of "
        "two joints.",
        "",
    ]
    for i, region in enumerate(scenario.regions):
        semi = ", ".join(f"{v:.3f}" for v in semi_axes(region)[0])
        theta0 = ", ".join(f"{v:.3f}" for v in region.theta0)
        lines.append(
            f"- Region {i}: theta0 = ({theta0}) rad, S1's semi-axes ({semi}) rad, "
            f"k = {region.k:.3f}."
        )
    return lines


def _coverage_sentence(coverage) -> str:
    """The report's coverage sentence, from the runs' checks: the torus
    grid's share in S1 (a float), the box sample's (estimate, lower bound,
    colliding, poses), or None for plane regions."""
    if isinstance(coverage, float):
        return (
            f"S1 covers {100 * coverage:.2f} % of the joint-space obstacle (the colliding "
            "configurations of the torus grid the run's checks measure). "
        )
    if coverage is None:
        return (
            "The regions are plane regions: their guarantee is for references in their planes, "
            "the scenario's own among them. Before every run, the deformed reference was "
            "checked clear of the obstacles by the margin at dense samples, and every colliding "
            "cell of each plane inside S2 was found inside S1. "
        )
    estimate, lower, colliding, drawn = coverage
    return (
        f"S1 covers {100 * estimate:.2f} % of the colliding poses among {drawn} drawn uniformly "
        f"from the joints' box ({colliding} collide; one-sided 95 % lower bound "
        f"{100 * lower:.2f} %). "
    )


def _report_markdown(files: dict[str, str], runs, scenario: Scenario, coverage) -> str:
    """report.md: ``coverage`` is the runs' checks' (_coverage_sentence)."""
    reference_min = next(iter(runs.values())).summary.reference_min_clearance_m
    shown = plots.featured(runs)
    covered = _coverage_sentence(coverage)
    lines = [
        *_intro(runs, scenario),
        "",
        "## Summary",
        "",
        summary_markdown(runs),
        "",
        f"The reference followed exactly reaches a clearance of {reference_min:.4f} m "
        f"({'a collision' if reference_min < 0 else 'no collision'}). {covered}"
        f"This table alone: [summary.md]({files['summary_md']}), "
        f"[summary.csv]({files['summary_csv']}).",
        "",
        "## Figures",
        "",
    ]
    for key, caption in _captions(files, shown, polar=scenario.polar):
        lines += [f"![{key}]({files[key]})", "", caption, ""]
    lines += _report_data(files, runs, shown)
    return "\n".join(lines) + "\n"


def write_paper_report(
    out: Path = DEFAULT_OUT,
    *,
    force: bool = False,
    scenario: Scenario = PAPER,
    animation: bool = True,
    progress=print,
) -> tuple[Path, dict[str, SimulationResult]]:
    """Runs every variant the scenario supports (the paper's three and
    governed; none, feedforward and governed for an arm of n joints) and
    writes the report folder ``out``: the paper's figures, or for an arm that
    is not the paper's kind (n joints, or ellipsoid regions) the per-joint
    ones, its joint space in two planes and its 3-D work space.

    The folder is built under a temporary name beside ``out`` and renamed into
    place at the end, marked as Swerve's (swerve.analysis.output); it is locked for the
    whole run, so a second writer of the same folder refuses at once.

    Raises:
        OutputRefused: ``out`` cannot be used (exists without ``force``, is not
            Swerve's, is locked...); nothing is run.
        SimulationError: a run failed; nothing is written.
    """
    out = check_report_folder(out, force=force, what=str(out))
    start = time.perf_counter()
    with output_lock(out, str(out)):
        tmp = temporary_folder(out)
        try:
            runs, files = _write_report_files(tmp, scenario, animation, progress)
            place_folder(tmp, out, list(files.values()) + ["report.md"], force=force, what=str(out))
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    progress(f"wrote {out}/report.md and {len(files)} files in {time.perf_counter() - start:.1f} s")
    return out, runs


def _run_variants(scenario: Scenario, progress) -> dict[str, SimulationResult]:
    """Every variant the scenario supports, run; progress one line each."""
    runs = {}
    variants = supported_variants(scenario)
    for i, variant in enumerate(variants, 1):
        t0 = time.perf_counter()
        run = simulate(scenario, variant=variant)
        runs[variant] = run
        s = run.summary
        progress(
            f"[{i}/{len(variants)}] {variant:<11} {s.duration_s:g} s simulated in "
            f"{time.perf_counter() - t0:.1f} s: peak rate "
            f"{max(s.max_joint_rate):.3f} rad/s, min clearance {s.min_clearance_m:.4f} m"
        )
    return runs


def _coverage(scenario: Scenario, runs, progress):
    """The regions' coverage as the runs' checks measured it (RegionChecks:
    the torus grid's share, a float; the box sample's (estimate, bound,
    colliding, poses); None for plane regions), and Figure 4's joint-space
    obstacle where psi's output map is polar (the paper's Figure 4 draws it
    on its own grid about theta0; None otherwise)."""
    coverage = next(iter(runs.values())).checks.coverage  # the checks measured it
    obstacle = None
    if scenario.polar:
        t0 = time.perf_counter()
        obstacle = measure_joint_space_obstacle(scenario)
        progress(f"Figure 4's joint-space obstacle posed in {time.perf_counter() - t0:.1f} s")
    if isinstance(coverage, float):
        progress(f"joint-space obstacle: S1 covers {100 * coverage:.2f} % (the run's checks)")
    elif coverage is not None:
        progress(
            f"joint-space obstacle: S1 covers "
            f"{100 * coverage[0]:.2f} % of {coverage[2]} colliding poses of {coverage[3]} "
            f"(95 % lower bound {100 * coverage[1]:.2f} %)"
        )
    return coverage, obstacle


def _figures(save, scenario: Scenario, swerve, runs, obstacle, reference) -> None:
    """Every figure of the report, each saved as soon as drawn: the per-joint
    traces (the paper's Figures 5 and 6), and where psi's output map is polar
    (the paper's kind of scenario: two joints, elliptic regions) the paper's
    Figures 4, 7 and 8 in joint space, (phi, r) and the work space; for any
    other arm its joint space cut by two planes and its 3-D work space; then
    clearance, time scales and torques. ``obstacle`` is the exact joint-space
    obstacle the paper's Figure 4 draws (None for other arms)."""
    first = next(iter(runs.values()))
    t_ref = first.traces["t"]
    polar = scenario.polar
    if polar:
        fitted = _fitted_beside(scenario)
        save(
            "fig4_joint_space",
            paper_figures.figure4_joint_space(scenario, obstacle, reference, fitted),
        )
        reference_clearance = first.traces["reference_clearance"]
        save(
            "fig4_workspace",
            paper_figures.figure4_workspace(
                scenario, swerve, t_ref, reference, reference_clearance
            ),
        )
    save("fig5_joint_rates", plots.figure5_joint_rates(runs, scenario.control.vmax))
    save("fig6_joint_angles", plots.figure6_joint_angles(runs, t_ref, reference))
    if polar:
        save("fig7_phi_r", paper_figures.figure7_phi_r(scenario, runs, reference))
        save("fig8_workspace", paper_figures.figure8_workspace(scenario, swerve, runs))
    else:
        _joint_space_figures(save, scenario, swerve, runs, reference)
    save("clearance", plots.clearance_figure(runs))
    save("time_scales", plots.time_scales_figure(runs))
    save("torques", plots.torques_figure(runs))


def _fitted_beside(scenario: Scenario) -> tuple:
    """The regions fitted from the geometry, which Figure 4 draws beside
    hand-given ones (none where they are the scenario's own, or none fit)."""
    try:
        fitted = [f.region for f in fit_regions(scenario, grid=scenario.fit.grid)]
    except ScenarioError:
        return ()
    return () if tuple(fitted) == scenario.regions else tuple(fitted)


def _joint_space_figures(save, scenario: Scenario, swerve, runs, reference) -> None:
    """An n-joint arm's joint space in two planes and its 3-D work space."""
    from swerve.analysis import arm_figures

    if arm_figures.has_plane(scenario):
        save("joint_space_principal", arm_figures.principal_plane_figure(scenario, runs, reference))
        plane = arm_figures.reference_plane(scenario.regions[0], reference)
        save(
            "joint_space_reference",
            arm_figures.principal_plane_figure(scenario, runs, reference, plane=plane),
        )
    save("workspace_3d", arm_figures.workspace_3d_figure(scenario, swerve, runs))


def _write_report_files(tmp: Path, scenario: Scenario, animation: bool, progress):
    runs = _run_variants(scenario, progress)
    t0 = time.perf_counter()
    coverage, obstacle = _coverage(scenario, runs, progress)
    budget.check("before the report")
    shown = plots.featured(runs)
    swerve = make_swerve_diagram(scenario, variant=shown, log_period=None)
    files = {}

    def put(key, name):
        files[key] = name
        return tmp / name

    dot = diagram_dot(swerve)
    render_dot(dot, put("diagram_svg", "diagram.svg"))
    render_dot(dot, put("diagram_png", "diagram.png"))
    path = scenario.path()
    t_ref = next(iter(runs.values())).traces["t"]
    reference = np.array([path.value(t) for t in t_ref])

    def save(key, fig):  # each as soon as drawn, so that one figure at a time is alive
        plots.save_figure(fig, put(key, f"{key}.png"))

    _figures(save, scenario, swerve, runs, obstacle, reference)
    columns = trace_columns(scenario)
    progress(f"figures drawn in {time.perf_counter() - t0:.1f} s")
    write_summary_csv(put("summary_csv", "summary.csv"), runs)
    (put("summary_md", "summary.md")).write_text(summary_markdown(runs) + "\n")
    for variant, run in runs.items():
        write_traces_csv(put(f"traces_{variant}", f"traces_{variant}.csv"), run, columns)
    if animation:
        t0 = time.perf_counter()
        write_animation(put("animation", f"animation_{shown}.html"), scenario, runs[shown], shown)
        progress(f"animation recorded in {time.perf_counter() - t0:.1f} s")
    (tmp / "report.md").write_text(_report_markdown(files, runs, scenario, coverage))
    return runs, files
