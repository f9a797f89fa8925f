"""``swerve scenes``: random scenes of several cylinders, seeded, on real runs.

Each scene (docs/reading.md, section 9; docs/several_obstacles.md reads the results):

- n cylinders (n drawn from the counts asked for) with radii in SCENE_RADII,
  their axes SCENE_DISTANCE from the arm's base at uniform angles, at least
  SCENE_GAP apart in the work space; a cylinder whose joint-space image is
  empty or wraps around the torus (link 1 reaches it) is drawn again.
- The regions fitted from the geometry as ``[region] fit = true`` fits them
  (one per joint-space component, on a SCENE_GRID grid). A scene whose regions
  cannot be kept apart (their S1 meet at k = fit.K_MIN) is refused,
  never run: the share refused is reported.
- A random reference (analysis.sweep.random_references): start and goal
  outside every S2, a straight segment that crosses at least one S1, held 1 s
  and then moved at a speed drawn in SCENE_SPEED times V_max, V_max drawn in
  SCENE_VMAX; the run lasts until the slowest traversal within V_max has had
  time to finish, plus 3 s (analysis.sweep.reference_scenario).

Every scene is written as a scenario file, so any one of them reruns with
``swerve simulate --scenario``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from swerve.analysis import arm_problems
from swerve.analysis.arm_problems import arm_table
from swerve.analysis.sweep import random_references, reference_scenario
from swerve.diagrams import budget
from swerve.diagrams.fitting import check_regions
from swerve.diagrams.region_fit import fit_ellipses
from swerve.diagrams.run import SimulationError, simulate
from swerve.diagrams.scenario import PAPER, Obstacle, Scenario
from swerve.diagrams.scenario_file import scenario_from_dict
from swerve.systems import fit
from swerve.systems.checks import ScenarioError
from swerve.systems.ellipsoid import EllipsoidRegion, nowhere

SCENE_RADII = (0.05, 0.12)
"""m: the cylinders' radii, uniform."""

SCENE_DISTANCE = (0.62, 0.82)
"""m: the distance of a cylinder's axis from the base, uniform (the paper's
arm: link 1's capsule reaches 0.46 m, the whole arm 0.76 m)."""

SCENE_GAP = 0.05
"""m: the least gap between two cylinders in the work space."""

SCENE_VMAX = (1.5, 5.0)
"""rad/s: V_max, uniform."""

SCENE_SPEED = (0.5, 1.0)
"""The undeformed reference's joint-rate, as a fraction of V_max, uniform."""

SCENE_GRID = 200
"""The fit's grid for scenes (the default 400 costs four times as much)."""

SETTLED = 0.05
"""rad: a run has settled when it ends within this of the goal."""

PEAK_MAX = 1.01
"""A run keeps the rate promise when its peak joint rate is at most this x V_max."""

MAX_DRAWS = 100
"""Draws of one cylinder (or of one scene's reference) before giving up."""


@dataclasses.dataclass(frozen=True)
class RandomScene:
    """One random scene: its scenario file's content (a plain dict, as
    scenario_from_dict reads it), or the reason it was refused."""

    index: int
    obstacles: int
    data: dict | None
    refused: str | None = None

    def scenario(self) -> Scenario:
        return scenario_from_dict(self.data)


def draw_scene(index: int, seed: int, counts, base=None, grid=SCENE_GRID, draws=None):
    """Scene ``index`` of the stream ``seed`` for the arm of ``base`` (the
    paper's when None), its obstacles placed as the arm's problem space says
    (arm_problems.space_of(base).placement: random_scene's ring for the
    paper's arm, random_arm_scene's spheres on the arm for any other).
    ``draws``, when given (a list), collects why each refused draw was."""
    base = PAPER if base is None else base
    if arm_problems.space_of(base).placement == "ring":
        return random_scene(index, seed, counts, base=base, grid=grid, draws=draws)
    return random_arm_scene(index, seed, counts, base, draws)


def random_arm_scene(index: int, seed: int, counts, base: Scenario, draws=None):
    """Scene ``index`` of the stream ``seed`` with spheres on the arm: a
    number of spheres drawn from ``counts``, their regions fitted, a
    reference through the first (arm_problems.draw_arm_problem)."""
    rng = np.random.default_rng([seed, index, 1])
    count = int(rng.choice(counts))
    draws = [] if draws is None else draws
    data = arm_problems.draw_arm_problem(
        index, seed, arm_problems.space_of(base), base.num_joints, draws, obstacles=count
    )
    if data is None:
        return RandomScene(index, count, None, draws[-1] if draws else "no problem found")
    return RandomScene(index, count, data)


def _in_image(base: Scenario, obstacle: Obstacle, grid: int) -> bool:
    """Whether the cylinder's joint-space image is one bounded component the
    method covers: the arm reaches it, and link 1 does not (no wrap)."""
    alone = base.replace(obstacles=[obstacle], regions=[nowhere()], **{"control.variant": "none"})
    try:
        fit_ellipses(alone, grid=grid)
    except ScenarioError:
        return False
    return True


def _random_obstacles(rng, n: int, base: Scenario, grid: int) -> list[Obstacle]:
    obstacles = []
    while len(obstacles) < n:
        for _ in range(MAX_DRAWS):
            radius = float(rng.uniform(*SCENE_RADII))
            d, angle = rng.uniform(*SCENE_DISTANCE), rng.uniform(0.0, 2 * math.pi)
            center = (round(float(d * math.cos(angle)), 4), round(float(d * math.sin(angle)), 4))
            candidate = Obstacle(center=center, radius=round(radius, 4))
            apart = all(
                math.dist(o.center, center) > o.radius + candidate.radius + SCENE_GAP
                for o in obstacles
            )
            if apart and _in_image(base, candidate, grid):
                obstacles.append(candidate)
                break
        else:
            raise RuntimeError(f"no cylinder found in {MAX_DRAWS} draws")
    return obstacles


def scene_dict(scenario: Scenario, grid: int) -> dict:
    """A scenario file's content (TOML tables as dicts) for a scene: its
    obstacles, ``[region] fit = true`` and its reference and V_max."""
    return {
        "duration": scenario.duration,
        "arm": arm_table(scenario.arm),
        "obstacles": [{"center": list(o.center), "radius": o.radius} for o in scenario.obstacles],
        "region": {"fit": True, "grid": grid},
        "control": {
            "variant": "governed",
            "output_map": scenario.output_map,
            "vmax": scenario.control.vmax,
        },
        "reference": {
            "times": list(scenario.reference.times),
            "waypoints": [list(w) for w in scenario.reference.waypoints],
        },
    }


def toml_text(data: dict) -> str:
    """A scene dict as TOML (the few types a scene holds: numbers, strings,
    booleans, lists of them, tables and arrays of tables)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    top = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, (dict, list))]
    lines = top + [""]
    for key, v in data.items():
        if isinstance(v, dict):
            lines += [f"[{key}]", *(f"{k} = {value(x)}" for k, x in v.items()), ""]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for table in v:
                lines += [f"[[{key}]]", *(f"{k} = {value(x)}" for k, x in table.items()), ""]
    return "\n".join(lines)


def random_scene(
    index: int, seed: int, counts=(2, 3), base: Scenario = PAPER, grid=SCENE_GRID, draws=None
):
    """Scene ``index`` of the stream ``seed`` (deterministic: the same pair
    gives the same scene, whichever other scenes are drawn). ``draws``, when
    given (a list), collects why each refused reference draw was refused."""
    rng = np.random.default_rng([seed, index])
    n = int(rng.choice(counts))
    obstacles = _random_obstacles(rng, n, base, grid)
    provisional = base.replace(
        obstacles=obstacles, regions=[nowhere()], **{"control.variant": "none"}
    )
    _, _, components, ellipses = fit_ellipses(provisional, grid=grid)
    for i in range(len(ellipses)):
        for j in range(i + 1, len(ellipses)):
            k = fit.K_MIN
            if fit.overlap(ellipses[i], k, ellipses[j], k):
                names = " and ".join("+".join(map(str, components[c].obstacles)) for c in (i, j))
                return RandomScene(
                    index, n, None, f"the regions of obstacles {names} cannot be kept apart"
                )
    # Regions with k = 1.3 to draw the reference against: start and goal 10 %
    # beyond them leave the fit a k of at least 1.36 > K_MIN.
    regions = [EllipsoidRegion(theta0=e.theta0, a=e.a, b=e.b, phi0=e.phi0, k=1.3) for e in ellipses]
    for _ in range(MAX_DRAWS):
        (waypoints,) = random_references(provisional, n=1, rng=rng, regions=regions)
        vmax = round(float(rng.uniform(*SCENE_VMAX)), 3)
        speed = float(rng.uniform(*SCENE_SPEED)) * vmax
        move = float(np.abs(np.subtract(waypoints[-1], waypoints[0])).max()) / speed
        drawn = base.replace(
            obstacles=obstacles,
            regions=[nowhere()],
            **{
                "reference.waypoints": waypoints,
                "reference.times": (0.0, 1.0, round(1.0 + move, 3)),
                "control.variant": "none",
            },
        )
        try:
            fitted = scenario_from_dict(scene_dict(drawn.replace(**{"control.vmax": vmax}), grid))
            # The duration from the deformed reference, which the fitted regions give.
            data = scene_dict(reference_scenario(fitted, vmax), grid)
            check_regions(scenario_from_dict(data), grid=grid)
        except ScenarioError as err:
            if draws is not None:
                draws.append(str(err))
            continue  # e.g. the segment meets a 2 pi copy of an S1: draw again
        return RandomScene(index, n, data)
    return RandomScene(index, n, None, f"no reference found in {MAX_DRAWS} draws")


def run_scene(scene: RandomScene, variant="governed", output_map="polar") -> dict:
    """One run of a scene: its figures as a row."""
    row = {"scene": scene.index, "obstacles": scene.obstacles, "variant": variant}
    if scene.data is None:
        return row | {"output_map": output_map, "refused": scene.refused}
    scenario = scene.scenario().replace(
        **{"control.variant": variant, "control.output_map": output_map}
    )
    row["output_map"] = output_map
    try:
        s = simulate(scenario).summary
    except SimulationError as err:
        s = err.result.summary
    peak = max(s.max_joint_rate) if s.max_joint_rate else math.nan
    error = s.final_error_rad
    return row | {
        "refused": None,
        "regions": len(scenario.regions),
        "vmax": scenario.control.vmax,
        "peak_over_vmax": peak / scenario.control.vmax,
        "collided": bool(s.collided),
        "min_clearance_m": s.min_clearance_m,
        "reference_min_clearance_m": s.reference_min_clearance_m,
        "final_error_rad": error,
        "settled": error is not None and error <= SETTLED,
        "settle_time_s": s.settle_time_s,
        "duration_s": scenario.duration,
        "failure": s.failure,
    }


def run_scenes(
    count: int,
    seed: int = 0,
    counts=(2, 3),
    variants=("governed",),
    output_maps=("polar",),
    grid=SCENE_GRID,
    progress=None,
    base: Scenario | None = None,
):
    """Scenes 0..count-1 of the stream ``seed`` for the arm of ``base`` (the
    paper's when None; draw_scene), each run for every variant and output
    map: (scenes, rows)."""
    scenes, rows = [], []
    start = time.perf_counter()
    for index in range(count):
        budget.check("between scenes")
        scene = draw_scene(index, seed, counts, base, grid)
        scenes.append(scene)
        for variant in variants:
            for output_map in output_maps:
                rows.append(run_scene(scene, variant, output_map))
                if progress:
                    r = rows[-1]
                    what = (
                        f"refused ({r['refused']})"
                        if r["refused"]
                        else f"peak/V_max {r['peak_over_vmax']:.3f} collided {r['collided']} "
                        f"settled {r['settled']}"
                    )
                    progress(
                        f"[scene {index + 1}/{count}] {variant} {output_map}: {what} "
                        f"({time.perf_counter() - start:.0f} s)"
                    )
    return scenes, rows


def summarize_scenes(rows) -> list[dict]:
    """Per variant and output map: scenes run and refused, collisions, the
    worst peak rate / V_max, the share within PEAK_MAX and the share settled."""
    out = []
    for key in dict.fromkeys((r["variant"], r["output_map"]) for r in rows):
        sel = [r for r in rows if (r["variant"], r["output_map"]) == key]
        ran = [r for r in sel if not r["refused"]]
        out.append(
            {
                "variant": key[0],
                "output_map": key[1],
                "scenes": len(sel),
                "refused": len(sel) - len(ran),
                "run": len(ran),
                "collisions": sum(r["collided"] for r in ran),
                "worst_peak_over_vmax": max((r["peak_over_vmax"] for r in ran), default=None),
                "within_rate": sum(r["peak_over_vmax"] <= PEAK_MAX for r in ran),
                "settled": sum(r["settled"] for r in ran),
                "failed": sum(bool(r["failure"]) for r in ran),
            }
        )
    return out


def scenes_markdown(summary) -> str:
    lines = [
        "| variant | output map | scenes | refused | run | collisions | worst peak / V_max | "
        f"peak <= {PEAK_MAX} V_max | settled within {SETTLED} rad |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        run = max(1, s["run"])
        worst = "-" if s["worst_peak_over_vmax"] is None else f"{s['worst_peak_over_vmax']:.3f}"
        lines.append(
            f"| {s['variant']} | {s['output_map']} | {s['scenes']} | {s['refused']} "
            f"({100 * s['refused'] / max(1, s['scenes']):.0f} %) | {s['run']} | "
            f"{s['collisions']} | {worst} | {100 * s['within_rate'] / run:.1f} % | "
            f"{100 * s['settled'] / run:.1f} % |"
        )
    return "\n".join(lines)


def write_scenes(out: Path, scenes, rows, *, force: bool) -> Path:
    """The folder, whole or not at all: scenes.csv (one row a run), scenes.md
    (the summary table) and scene-NNN.toml for every scene that was run."""
    from swerve.analysis.output import write_folder

    def fill(tmp: Path) -> list[str]:
        fields = list(dict.fromkeys(k for r in rows for k in r))
        with open(tmp / "scenes.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows([{k: "" if r.get(k) is None else r[k] for k in fields} for r in rows])
        (tmp / "scenes.md").write_text(scenes_markdown(summarize_scenes(rows)) + "\n")
        files = ["scenes.csv", "scenes.md"]
        for scene in scenes:
            if scene.data is not None:
                files.append(f"scene-{scene.index:03d}.toml")
                (tmp / files[-1]).write_text(toml_text(scene.data))
        return files

    return write_folder(out, fill, force=force)
