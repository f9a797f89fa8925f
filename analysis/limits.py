"""Where the method stops working: the full variant under model error, torque
saturation, sensor noise, a digital controller, another reference and other V_max.

``swerve limits`` runs every case and prints the table docs/limits.md shows.
"""

from __future__ import annotations

import dataclasses

from swerve.diagrams import budget
from swerve.diagrams.fitting import k_for_reference
from swerve.diagrams.run import SimulationError, simulate
from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.summary import Summary

NOISE = (1e-3, 1e-2)
"""Sensor noise: standard deviations on theta (rad) and theta_dot (rad/s), redrawn
every millisecond (an encoder of about 0.06 degree and a differentiated rate)."""

REFERENCE_B = ((2.6, -0.5), (2.6, -0.5), (0.4, 0.6))
"""A second reference: a diagonal across the obstacle region from its lower
side (theta2 < 0 at the start), right to left, over the paper's times."""


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    changes: dict

    def scenario(self, base: Scenario = PAPER, variant: str = "full") -> Scenario:
        """The case's scenario; k is lowered where the case's reference starts
        or ends inside S2 (docs/reading.md, section 8's rule; reference B's start does)."""
        return k_for_reference(base.replace(**{"control.variant": variant}, **self.changes))


CASES = (
    Case("the paper's experiment", {}),
    Case("controller's rho +20 %", {"control.model_scale": 1.2}),
    Case("controller's rho -20 %", {"control.model_scale": 0.8}),
    Case("torque saturation 60 N m", {"control.torque_limit": 60.0}),
    Case("torque saturation 25 N m", {"control.torque_limit": 25.0}),
    Case("noise 1e-3 rad, 1e-2 rad/s", {"sensor.noise": NOISE}),
    Case("digital controller 1 ms", {"control.period": 1e-3}),
    Case("digital controller 5 ms", {"control.period": 5e-3}),
    Case("reference B (diagonal, lower side)", {"reference.waypoints": REFERENCE_B}),
    Case("V_max = 4 rad/s", {"control.vmax": 4.0}),
    Case("V_max = 6 rad/s", {"control.vmax": 6.0}),
)


def verdict(summary: Summary, scenario: Scenario) -> str:
    """'holds', or what failed: collision, rate above V_max, no settling, a stop."""
    failed = []
    if summary.failure:
        failed.append("run stopped")
    if summary.collided:
        failed.append("collision")
    if (summary.rate_violation or 0.0) > 0:
        failed.append("rate above V_max")
    settle = summary.settle_time_s
    if settle is None or settle > scenario.path().end_time + 0.5:
        failed.append("late or no settling")
    return "holds" if not failed else ", ".join(failed)


def run_case(case: Case, base: Scenario = PAPER, on_failure=None, variant: str = "full") -> dict:
    """One case's row; ``on_failure(case, result)`` is told of a failed run
    (e.g. to keep its traces)."""
    scenario = case.scenario(base, variant)
    try:
        summary = simulate(scenario).summary
    except SimulationError as err:
        summary = err.result.summary
        if on_failure is not None:
            on_failure(case, err.result)
    return {"case": case.name, "summary": summary, "verdict": verdict(summary, scenario)}


def run_limits(
    cases=CASES, base: Scenario = PAPER, progress=None, on_failure=None, variant: str = "full"
) -> list[dict]:
    rows = []
    for i, case in enumerate(cases, 1):
        rows.append(run_case(case, base, on_failure, variant))
        # A run the command's budget cut keeps its traces (on_failure), and
        # the command stops: its verdict would be the deadline's, not the case's.
        budget.check("after a case")
        if progress:
            s = rows[-1]["summary"]
            progress(
                f"[{i}/{len(cases)}] {case.name}: {rows[-1]['verdict']} ({s.sim_wall_s:.1f} s)"
            )
    return rows


def limits_markdown(rows) -> str:
    def num(v, fmt, none="never"):
        return none if v is None else format(v, fmt)

    def yes(v):
        return "-" if v is None else "yes" if v else "no"

    lines = [
        "| case | peak rate θ̇1, θ̇2 (rad/s) | V_max | rate_violation (rad/s) | min clearance (m) "
        "| collided | entered S1 | settle time (s) | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        s = row["summary"]
        rates = ", ".join(f"{v:.3f}" for v in s.max_joint_rate or ()) or "-"
        lines.append(
            f"| {row['case']} | {rates} | {s.vmax:g} | {num(s.rate_violation, '.3f', '-')} "
            f"| {num(s.min_clearance_m, '.4f', '-')} | {yes(s.collided)} | {yes(s.entered_s1)} "
            f"| {num(s.settle_time_s, '.3f')} | {row['verdict']} |"
        )
    return "\n".join(lines)
