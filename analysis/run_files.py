"""A run's files: the summary table (CSV and Markdown) and the traces (one CSV
row per logged sample; the columns of the paper's arm, or of an n-joint arm
joint by joint).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from swerve.diagrams.run import SimulationResult
from swerve.diagrams.scenario import Scenario
from swerve.diagrams.summary import report_columns
from swerve.systems.composition import PolarMap


def arm_trace_columns(n: int, output=None) -> list[tuple]:
    """The traces files' (column, unit, trace, index) for n joints: one
    column per joint of every per-joint signal; x and x_ref named by psi's
    output map ``output`` (a composition.IdentityMap or PolarMap: x1 ... xn
    for the identity, the default; phi, nu and phi_ref, r_ref for the polar
    map)."""

    def joints(name, unit, trace, first=0):
        return [(name.format(j + 1), unit, trace, first + j) for j in range(n)]

    def coordinates(names, default, suffix, unit, trace):
        names = names or [f"{default}{j + 1}" for j in range(n)]
        return [(name + suffix, unit, trace, j) for j, name in enumerate(names)]

    x_names = getattr(output, "coordinates", None)
    ref_names = getattr(output, "reference_coordinates", None)
    return [
        ("t", "s", "t", None),
        *joints("theta{}", "rad", "theta"),
        *joints("theta{}_dot", "rad/s", "theta_dot"),
        *joints("torque{}", "N m", "torque"),
        *coordinates(x_names, "x", "", "rad", "x"),
        *coordinates(x_names, "x", "_dot", "rad/s", "x_rate"),
        *coordinates(ref_names, "x_ref", "", "rad", "x_ref"),
        *coordinates(ref_names, "x_ref", "_dot", "rad/s", "x_ref_rate"),
        *joints("theta_d{}", "rad", "theta_d"),
        *joints("theta_r{}", "rad", "theta_r"),
        ("tau", "s", "tau", None),
        ("s", "1", "s", None),
        *joints("s{}", "1", "s_feedback"),
        ("clearance", "m", "clearance", None),
        ("reference_clearance", "m", "reference_clearance", None),
        ("slack", "1", "slack", None),
        *joints("q_cmd{}", "rad", "diffik_reference"),
        *joints("v_cmd{}", "rad/s", "diffik_reference", n),
    ]


TRACE_COLUMNS = arm_trace_columns(2, PolarMap((0.0, 0.0)))
"""The columns of the paper's runs: two joints, psi's polar output map."""


def summary_rows(runs: dict[str, SimulationResult]) -> list[list]:
    """The summary table's rows, one per variant, as numbers (None: never settled)."""
    return report_columns([run.summary for run in runs.values()])[1]


def _headers(runs):
    return report_columns([run.summary for run in runs.values()])[0]


def write_summary_csv(path: Path, runs) -> Path:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(_headers(runs))
        for row in summary_rows(runs):
            writer.writerow(
                ["" if v is None else (repr(v) if isinstance(v, float) else v) for v in row]
            )
    return path


def summary_markdown(runs) -> str:
    def cell(v):
        if v is None:
            return "never"
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    headers = _headers(runs)
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in summary_rows(runs)]
    return "\n".join(lines)


def trace_columns(scenario: Scenario) -> list[tuple]:
    """The traces files' columns for a scenario: its joints, x named by its
    psi's output map (arm_trace_columns)."""
    return arm_trace_columns(scenario.num_joints, scenario.transform().output_map)


def write_traces_csv(path: Path, run: SimulationResult, columns=None) -> Path:
    """The run's traces as CSV, one column per signal it has (a baseline logs
    no x, x_ref, s or tau), units in the header; ``columns`` as
    trace_columns(scenario) gives them, or when None those of the run's own
    scenario (for as many joints as the run has where it has none)."""
    if columns is None and run.scenario is not None:
        columns = trace_columns(run.scenario)
    elif columns is None:
        columns = arm_trace_columns(run.traces["theta"].shape[1])
    data_columns, names = [], []
    for name, unit, trace, index in columns:
        if trace not in run.traces:
            continue
        data = run.traces[trace]
        data_columns.append(data if index is None else data[:, index])
        names.append(f"{name} [{unit}]")
    header = ",".join(names)
    np.savetxt(
        path, np.column_stack(data_columns), delimiter=",", header=header, comments="", fmt="%.9g"
    )
    return path
