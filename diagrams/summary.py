"""The summary of one run: one dataclass whose fields carry their units and meaning.

``swerve simulate --json`` prints ``Summary.as_dict()``; its printed table is
``Summary.table()``; the report's summary table and CSV read ``COLUMNS``; the
docs' list of keys is ``keys_markdown()`` (``python -m swerve.diagrams.summary``
prints it). A figure that a run cannot give (a run too short to have a finite
sample, a block the variant does not have) is None, and null in JSON.
"""

from __future__ import annotations

import dataclasses
import sys


def _field(unit: str, doc: str, *, label: str | None = None, sampled: bool = False, column=None):
    """A Summary field: its unit, its meaning, its row label in the printed
    table (None: not printed), whether it needs a sample of the run, and its
    column in the report's table of variants (None: not there; a list per
    joint gets one column per joint)."""
    meta = {"unit": unit, "doc": doc, "label": label, "sampled": sampled, "column": column}
    return dataclasses.field(default=None, metadata=meta)


@dataclasses.dataclass(frozen=True)
class Summary:
    """The figures of one run; each field's metadata gives its unit and meaning."""

    variant: str | None = _field("", "the controller that ran", label="variant", column="variant")
    vmax: float | None = _field("rad/s", "the joint-rate bound V_max", label="V_max")
    gamma: list | None = _field("1", "(gamma1, gamma2) of the paper's feedback scales")
    controller: str | None = _field(
        "", '"continuous", or the digital controller\'s period', label="controller"
    )
    control_period_s: float | None = _field(
        "s", "the digital controller's period; null: continuous"
    )
    final_reference_rad: list | None = _field(
        "rad", "the final reference psi^-1(x_r(end)) the arm settles at, per joint"
    )
    duration_s: float | None = _field("s", "the simulated time", sampled=True)
    max_joint_rate: list | None = _field(
        "rad/s",
        "the peak |theta_dot| per joint",
        label="peak joint rate",
        sampled=True,
        column="peak rate",
    )
    rate_violation: float | None = _field(
        "rad/s",
        "how far the peak joint rate exceeds V_max (0: never)",
        label="rate above V_max",
        sampled=True,
    )
    time_above_vmax_s: float | None = _field(
        "s",
        "how long any joint rate is above V_max",
        label="time above V_max",
        sampled=True,
        column="time above V_max",
    )
    min_clearance_m: float | None = _field(
        "m",
        "the smallest signed distance from the arm to an obstacle (refined between samples)",
        label="min clearance",
        sampled=True,
        column="min clearance",
    )
    reference_min_clearance_m: float | None = _field(
        "m",
        "the same for the undeformed reference theta_r followed exactly",
        label="reference's min clearance",
        sampled=True,
    )
    collided: bool | None = _field("", "the clearance went below 0", label="collided", sampled=True)
    entered_s1: bool | None = _field(
        "", "the arm entered an obstacle region S1", label="entered S1", sampled=True
    )
    min_r_over_mu: float | None = _field(
        "1", "the smallest r / mu(phi) over the run (< 1: inside S1)", sampled=True
    )
    joint_limit_violation: float | None = _field(
        "rad",
        "the most any joint went past the model's position limits (0: never)",
        label="past a joint limit",
        sampled=True,
    )
    region_guarantee: str | None = _field(
        "",
        'what the run\'s regions were checked for: "every reference" (their S1 cover the '
        'obstacles\' joint-space image) or "references in the plane" (plane regions: the '
        "deformed reference checked)",
        label="regions checked for",
    )
    settle_time_s: float | None = _field(
        "s",
        "when every joint stays within 0.01 rad of the final reference; null: never",
        label="settle time",
        sampled=True,
        column="settle time",
    )
    final_error_rad: float | None = _field(
        "rad",
        "the largest joint error to the final reference at the end",
        label="final error",
        sampled=True,
        column="final error",
    )
    max_s: float | None = _field("1", "the peak feedforward time scale s of eta", sampled=True)
    max_s_feedback: list | None = _field(
        "1", "the peak feedback time scales (s1, s2)", sampled=True
    )
    peak_torque_nm: list | None = _field(
        "N m",
        "the peak |torque| per joint",
        label="peak torque",
        sampled=True,
        column="peak torque",
    )
    time_to_goal_s: float | None = _field(
        "s",
        "when every joint stays within 0.05 rad of the final reference (the bench's "
        "success threshold); null: never",
        sampled=True,
    )
    joint_path_rad: float | None = _field(
        "rad", "the length of the arm's path in joint space, sum of |d theta|", sampled=True
    )
    tip_path_m: float | None = _field("m", "the length of the tip's path in space", sampled=True)
    controller_time_median_us: float | None = _field(
        "us",
        "with time_controller: the median wall time of one control update (one evaluation of "
        "the torque; one differential-IK solve for diffik)",
    )
    controller_time_p99_us: float | None = _field("us", "with time_controller: its 99th percentile")
    sim_wall_s: float | None = _field(
        "s", "the simulation's wall time", label="simulation wall time"
    )
    cbf_relaxed_share: float | None = _field(
        "1", "cbf_qp: the share of logged steps whose barrier was relaxed"
    )
    cbf_qp_evaluations: int | None = _field(
        "1", "cbf_qp: the programs posed, over every evaluation"
    )
    cbf_qp_nominal_evaluations: int | None = _field(
        "1", "cbf_qp: those the nominal command met (no solver call)"
    )
    cbf_qp_relaxed_evaluations: int | None = _field("1", "cbf_qp: those that needed the relaxation")
    cbf_qp_failed_evaluations: int | None = _field(
        "1", "cbf_qp: relaxed programs the solver failed on (the nominal command passed)"
    )
    governor_capped: bool | None = _field(
        "", "governed: the barrier's sigma reached its cap (model error or discretisation)"
    )
    steps: int | None = _field("1", "the integrator's steps")
    derivative_evaluations: int | None = _field("1", "the integrator's derivative evaluations")
    failure: str | None = _field("", "why the run stopped early; null: it ran to the end")

    def as_dict(self) -> dict:
        """Every field by name: what ``swerve simulate --json`` prints."""
        return dataclasses.asdict(self)

    def table(self) -> str:
        """The fields that have a label, one "label (unit)  value" line each."""

        def fmt(value):
            if value is None:
                return "never"
            if isinstance(value, bool):
                return "yes" if value else "no"
            if isinstance(value, float):
                return f"{value:.4g}"
            if isinstance(value, list):
                return ", ".join(fmt(v) for v in value)
            return str(value)

        rows = [
            (_label(f), fmt(getattr(self, f.name)))
            for f in dataclasses.fields(self)
            if f.metadata["label"]
        ]
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _label(f) -> str:
    unit = f.metadata["unit"]
    return f"{f.metadata['label']} ({unit})" if unit and unit != "1" else f.metadata["label"]


SAMPLED_FIGURES = tuple(f.name for f in dataclasses.fields(Summary) if f.metadata["sampled"])
"""The fields that need at least one sample of the run."""


def report_columns(summaries) -> tuple[list[str], list[list]]:
    """The report's table of variants: (headers, one row per summary), from
    the fields with a column; a per-joint list gets a column per joint."""
    fields = [f for f in dataclasses.fields(Summary) if f.metadata["column"]]
    joints = max((len(s.max_joint_rate or ()) for s in summaries), default=0)
    headers, reads = [], []
    for f in fields:
        unit = f.metadata["unit"]
        name, per_joint = f.metadata["column"], f.type.startswith("list")
        for j in range(joints) if per_joint else [None]:
            title = name if j is None else f"{name} joint {j + 1}"
            headers.append(f"{title} ({unit})" if unit and unit != "1" else title)
            reads.append((f.name, j))
    rows = [
        [
            (getattr(s, n) or [None] * joints)[j] if j is not None else getattr(s, n)
            for n, j in reads
        ]
        for s in summaries
    ]
    return headers, rows


def keys_markdown() -> str:
    """The list of summary keys that docs/summary.md shows."""
    lines = ["| key | unit | meaning |", "|---|---|---|"]
    for f in dataclasses.fields(Summary):
        doc = f.metadata["doc"].replace("|", "\\|")  # a Markdown table's cell
        lines.append(f"| `{f.name}` | {f.metadata['unit']} | {doc} |")
    return "\n".join(lines)


def json_help() -> str:
    """The ``--json`` option's help: the keys, from the fields."""
    names = ", ".join(f.name for f in dataclasses.fields(Summary))
    return f"print the summary as one JSON object with the keys {names} (docs/summary.md)"


if __name__ == "__main__":  # pragma: no cover - the docs' generator
    print(keys_markdown())
    sys.exit(0)
