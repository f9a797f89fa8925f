"""``swerve sweep``: V_max x reference x variant, on real closed-loop runs.

The references: the paper's (38), its reverse, the Limits table's reference B,
and random references that cross the obstacle region (seeded), each run long
enough for the slowest variant to settle. Every run is summarised by its peak
joint rate over V_max, collision, and settle delay after the reference ends.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from swerve.analysis.limits import REFERENCE_B
from swerve.diagrams import budget
from swerve.diagrams.fitting import k_for_reference
from swerve.diagrams.run import SimulationError, simulate
from swerve.diagrams.scenario import PAPER, Initial, Scenario
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram
from swerve.systems import fit
from swerve.systems.checks import MAX_DURATION

VMAXES = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
"""rad/s: the V_max values of the default sweep (docs/limits.md)."""

SWEEP_VARIANTS = ("full", "governed")

REVERSE = ((3.14, 0.4), (3.14, 0.4), (0.0, 0.4))
"""The paper's reference run backwards: from (3.14, 0.4) to (0, 0.4) over the
paper's times (held 1 s, then 3 s)."""

NAMED_REFERENCES = {
    "paper": PAPER.reference.waypoints,
    "reverse": REVERSE,
    "B": REFERENCE_B,
}

REFERENCE_NAMES = (*NAMED_REFERENCES, "random")
"""What a sweep's references can be: the named ones, and "random"."""


def sweep_applies(scenario: Scenario) -> bool:
    """Whether ``swerve sweep`` runs on the scenario's arm: its references
    (REFERENCE_NAMES: the paper's (38), its reverse, the Limits table's B,
    and random ones drawn in the 2 pi square of the first region) are paths
    of two joints, so they run on an arm of two joints only; ``swerve bench
    --scenario`` draws random problems for an arm of any number."""
    return all(len(w[0]) == scenario.num_joints for w in NAMED_REFERENCES.values())


SETTLE_MARGIN = 3.0
"""s: time given after the slowest traversal to settle."""


def deformed_path_length(scenario: Scenario, samples_per_rad: int = 200) -> float:
    """The deformed reference psi^-1(P(theta_r))'s length in the max-norm, rad:
    the least time any controller within V_max needs to follow it is this / V_max."""
    from swerve.diagrams.planning import deformed as deformed_pose

    transform = scenario.transform()

    def deformed(theta):
        return deformed_pose(transform, theta)

    total = 0.0
    points = scenario.reference.waypoints
    for a, b in zip(points, points[1:], strict=False):
        a, b = np.asarray(a), np.asarray(b)
        n = max(2, int(np.abs(b - a).max() * samples_per_rad) + 1)
        path = [deformed(a + (b - a) * u) for u in np.linspace(0, 1, n)]
        total += float(np.abs(np.diff(path, axis=0)).max(axis=1).sum())
    return total


def reference_scenario(base: Scenario, vmax: float) -> Scenario:
    """``base`` at ``vmax``, run long enough to settle: the reference's end or
    its slowest traversal at V_max (1.5 times the least time), plus
    SETTLE_MARGIN."""
    times = base.reference.times
    move_start = times[1] if len(times) > 2 else times[0]
    slowest = move_start + 1.5 * deformed_path_length(base) / vmax
    duration = min(MAX_DURATION, max(times[-1], slowest) + SETTLE_MARGIN)
    # The arm starts at rest on the reference's first waypoint, and k is
    # lowered where that start or the goal lies inside S2.
    return k_for_reference(
        base.replace(
            duration=duration,
            initial=Initial(),
            **{"control.vmax": vmax},
        )
    )


def random_references(
    scenario: Scenario = PAPER, n: int = 10, seed: int = 0, *, rng=None, regions=None
):
    """``n`` references that cross an S1 (seeded, deterministic): start and
    goal drawn in the 2 pi square about the first theta0, outside every S2
    with a 10 % margin, the arm clear of the obstacles at both, joined by a
    straight segment that passes through at least one S1 (not through any
    theta0), held 1 s then moved over 3 s as in (38). ``rng`` (a numpy
    Generator) replaces ``seed`` where the caller draws more from one stream;
    ``regions`` replace the scenario's (whose geometry is still used).

    Returns a list of waypoint tuples for the paper's times (0, 1, 4).
    """
    regions = scenario.regions if regions is None else tuple(regions)
    rng = np.random.default_rng(seed) if rng is None else rng
    swerve = make_swerve_diagram(scenario, log_period=None)
    theta0 = np.array(regions[0].theta0)
    centres = np.array([r.theta0 for r in regions])
    out = []
    for _ in range(100000):
        if len(out) == n:
            break
        start, goal = theta0 + rng.uniform(-np.pi + 0.1, np.pi - 0.1, (2, 2))
        if any(fit.inside(r, [start, goal], wrapped=False, scale=1.1 * r.k).any() for r in regions):
            continue  # start and goal outside every S2, with a 10 % margin
        u = np.linspace(0.0, 1.0, 401)
        segment = start + np.outer(u, goal - start)
        crosses = any(fit.inside(r, segment, wrapped=False, scale=0.9).any() for r in regions)
        near = np.linalg.norm(segment[:, None, :] - centres[None], axis=2).min()
        if not crosses or near < 0.05:
            continue  # must pass an S1 (deeper than 10 %), not through a theta0
        if clearance_along(swerve, [start, goal]).min() <= 0.01:
            continue
        waypoint = (tuple(float(v) for v in start),) * 2 + (tuple(float(v) for v in goal),)
        out.append(waypoint)
    if len(out) < n:
        raise RuntimeError(f"found only {len(out)} of {n} random references that cross S1")
    return out


@dataclasses.dataclass(frozen=True)
class SweepGrid:
    """What ``swerve sweep`` runs: every V_max x reference x variant."""

    vmaxes: tuple[float, ...] = VMAXES
    references: tuple[str, ...] = ("paper", "reverse", "B", "random")
    random: int = 10
    seed: int = 0
    variants: tuple[str, ...] = SWEEP_VARIANTS

    def check(self) -> SweepGrid:
        """Refuses a grid that would run a value twice or run nothing;
        raises ScenarioError naming the grid key (vmax, references, random,
        variants)."""
        from swerve.systems.checks import ScenarioError

        for key, values in (
            ("vmax", self.vmaxes),
            ("references", self.references),
            ("variants", self.variants),
        ):
            twice = [v for i, v in enumerate(values) if v in values[:i]]
            if twice:
                raise ScenarioError(
                    key, list(values), f"{twice[0]} is given twice; give each value at most once"
                )
        if self.random == 0 and set(self.references) == {"random"}:
            raise ScenarioError(
                "random",
                0,
                "with the random references only, the sweep would run nothing: give at least "
                "one random reference, or another reference",
            )
        return self

    def cases(self, base: Scenario = PAPER):
        """(reference name, waypoints) for every reference of the grid."""
        out = []
        for name in self.references:
            if name == "random":
                refs = random_references(base, self.random, self.seed)
                out += [(f"random {i + 1}", w) for i, w in enumerate(refs)]
            else:
                out.append((name, NAMED_REFERENCES[name]))
        return out


def run_sweep(grid: SweepGrid, base: Scenario = PAPER, progress=None, on_failure=None):
    """One row per run: variant, V_max, reference and the run's figures."""
    from swerve.diagrams.scenario import check_variant_supported

    for variant in grid.variants:  # before any run: a variant the scenario's psi cannot run
        check_variant_supported(base, variant, key="variants")
    rows = []
    cases = grid.cases(base)
    total = len(cases) * len(grid.vmaxes) * len(grid.variants)
    start = time.perf_counter()
    for name, waypoints in cases:
        reference = base.replace(
            **{"reference.waypoints": waypoints, "reference.times": (0.0, 1.0, 4.0)}
        )
        for vmax in grid.vmaxes:
            scenario = reference_scenario(reference, vmax)
            for variant in grid.variants:
                budget.check("between runs")
                try:
                    summary = simulate(scenario, variant=variant).summary
                except SimulationError as err:
                    summary = err.result.summary
                    if on_failure is not None:
                        on_failure(f"{variant}-{name}-{vmax:g}".replace(" ", "_"), err.result)
                rows.append(_row(variant, vmax, name, scenario, summary))
                if progress:
                    r = rows[-1]
                    progress(
                        f"[{len(rows)}/{total}] {variant:<8} V_max {vmax:<4g} {name:<9} "
                        f"peak/V_max {r['peak_over_vmax']:.3f} "
                        f"({time.perf_counter() - start:.0f} s)"
                    )
    return rows


def _row(variant, vmax, name, scenario, s) -> dict:
    peak = max(s.max_joint_rate) if s.max_joint_rate else math.nan
    settle = s.settle_time_s
    end = scenario.path().end_time
    return {
        "variant": variant,
        "vmax": vmax,
        "reference": name,
        "duration_s": scenario.duration,
        "peak_rate": peak,
        "peak_over_vmax": peak / vmax,
        "collided": bool(s.collided),
        "min_clearance_m": s.min_clearance_m,
        "settle_time_s": settle,
        "settle_delay_s": None if settle is None else settle - end,
        "failure": s.failure,
    }


def aggregate(rows) -> list[dict]:
    """Per variant and V_max: the worst ratio, collisions, unsettled runs and
    the worst settle delay over the references."""
    out = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        for vmax in dict.fromkeys(r["vmax"] for r in rows):
            sel = [r for r in rows if r["variant"] == variant and r["vmax"] == vmax]
            if not sel:
                continue
            delays = [r["settle_delay_s"] for r in sel if r["settle_delay_s"] is not None]
            out.append(
                {
                    "variant": variant,
                    "vmax": vmax,
                    "runs": len(sel),
                    "worst_peak_over_vmax": max(r["peak_over_vmax"] for r in sel),
                    "collisions": sum(r["collided"] for r in sel),
                    "unsettled": sum(r["settle_delay_s"] is None for r in sel),
                    "failed": sum(bool(r["failure"]) for r in sel),
                    "worst_settle_delay_s": max(delays) if delays else None,
                }
            )
    return out


def sweep_markdown(rows) -> str:
    lines = [
        "| variant | V_max (rad/s) | runs | worst peak rate / V_max | collisions | unsettled "
        "| worst settle delay (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for a in aggregate(rows):
        delay = "n/a" if a["worst_settle_delay_s"] is None else f"{a['worst_settle_delay_s']:.2f}"
        lines.append(
            f"| {a['variant']} | {a['vmax']:g} | {a['runs']} | {a['worst_peak_over_vmax']:.3f} "
            f"| {a['collisions']} | {a['unsettled']} | {delay} |"
        )
    return "\n".join(lines)


COLUMNS = (
    "variant",
    "vmax",
    "reference",
    "duration_s",
    "peak_rate",
    "peak_over_vmax",
    "collided",
    "min_clearance_m",
    "settle_time_s",
    "settle_delay_s",
    "failure",
)


def write_sweep_csv(path: Path, rows) -> Path:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: "" if r[k] is None else r[k] for k in COLUMNS})
    return path


def sweep_figure(path: Path, rows) -> Path:
    """Peak rate / V_max against V_max, per variant: the worst over the
    references (line) and every run (dots)."""
    from matplotlib.figure import Figure

    from swerve.analysis.plots import COLORS, LABELS, LINESTYLES, save_figure

    fig = Figure(figsize=(8, 4.8))
    ax = fig.subplots()
    for a_variant in dict.fromkeys(r["variant"] for r in rows):
        sel = [r for r in rows if r["variant"] == a_variant]
        ax.plot(
            [r["vmax"] for r in sel],
            [r["peak_over_vmax"] for r in sel],
            ".",
            color=COLORS[a_variant],
            alpha=0.35,
            ms=5,
        )
        worst = [a for a in aggregate(rows) if a["variant"] == a_variant]
        ax.plot(
            [a["vmax"] for a in worst],
            [a["worst_peak_over_vmax"] for a in worst],
            LINESTYLES[a_variant],
            marker="o",
            color=COLORS[a_variant],
            label=f"{LABELS[a_variant]}: worst {max(a['worst_peak_over_vmax'] for a in worst):.3f}",
        )
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhspan(1.0, 1.01, color="k", alpha=0.08, label="the bound (1.01 V_max)")
    ax.set(
        xlabel="V_max (rad/s)",
        ylabel="peak joint rate / V_max",
        title="Peak joint rate over V_max: every reference (dots), the worst (line)",
    )
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


GRID_KEYS = ("vmax", "references", "random", "seed", "variants")


def grid_from_dict(data: dict, where: str = "") -> SweepGrid:
    """A SweepGrid from a grid file's table (keys GRID_KEYS); raises ScenarioError."""
    from swerve.diagrams.variants import VARIANTS
    from swerve.systems.checks import ScenarioError, number

    unknown = sorted(set(data) - set(GRID_KEYS))
    if unknown:
        raise ScenarioError(
            f"{where}{unknown[0]}", "...", f"unknown key (known keys: {', '.join(GRID_KEYS)})"
        )
    fields = {}
    if "vmax" in data:
        values = data["vmax"]
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where}vmax", values, "must be a list of one or more V_max")
        fields["vmaxes"] = tuple(
            number(f"control.vmax[{i}]", v, low=0) for i, v in enumerate(values)
        )
    if "references" in data:
        refs = data["references"]
        if not isinstance(refs, list) or not refs or any(r not in REFERENCE_NAMES for r in refs):
            raise ScenarioError(
                f"{where}references",
                refs,
                f"must be a list of names from {', '.join(REFERENCE_NAMES)}",
            )
        fields["references"] = tuple(refs)
    for key, high in (("random", 100), ("seed", 2**32 - 1)):
        if key in data:
            value = data[key]
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= high:
                raise ScenarioError(f"{where}{key}", value, f"must be a whole number 0..{high}")
            fields[key] = value
    if "variants" in data:
        variants = data["variants"]
        if (
            not isinstance(variants, list)
            or not variants
            or any(v not in VARIANTS for v in variants)
        ):
            raise ScenarioError(
                f"{where}variants", variants, f"must be a list of names from {', '.join(VARIANTS)}"
            )
        fields["variants"] = tuple(variants)
    try:
        return SweepGrid(**fields).check()
    except ScenarioError as err:
        raise ScenarioError(f"{where}{err.key}", err.value, err.accepted) from None


def write_sweep(out: Path, rows, *, force: bool) -> Path:
    """The sweep's folder, whole or not at all: sweep.csv (one row a run),
    sweep.md (the table) and sweep_peak_rate.png."""
    from swerve.analysis.output import write_folder

    def fill(tmp: Path) -> list[str]:
        write_sweep_csv(tmp / "sweep.csv", rows)
        (tmp / "sweep.md").write_text(sweep_markdown(rows) + "\n")
        sweep_figure(tmp / "sweep_peak_rate.png", rows)
        return ["sweep.csv", "sweep.md", "sweep_peak_rate.png"]

    return write_folder(out, fill, force=force)
