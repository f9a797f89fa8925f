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

TRACE_COLUMNS = [
    ("t", "s", "t", None),
    ("theta1", "rad", "theta", 0),
    ("theta2", "rad", "theta", 1),
    ("theta1_dot", "rad/s", "theta_dot", 0),
    ("theta2_dot", "rad/s", "theta_dot", 1),
    ("torque1", "N m", "torque", 0),
    ("torque2", "N m", "torque", 1),
    ("phi", "rad", "x", 0),
    ("nu", "rad", "x", 1),
    ("phi_dot", "rad/s", "x_rate", 0),
    ("nu_dot", "rad/s", "x_rate", 1),
    ("phi_ref", "rad", "x_ref", 0),
    ("r_ref", "rad", "x_ref", 1),
    ("phi_ref_dot", "rad/s", "x_ref_rate", 0),
    ("r_ref_dot", "rad/s", "x_ref_rate", 1),
    ("theta_d1", "rad", "theta_d", 0),
    ("theta_d2", "rad", "theta_d", 1),
    ("theta_r1", "rad", "theta_r", 0),
    ("theta_r2", "rad", "theta_r", 1),
    ("tau", "s", "tau", None),
    ("s", "1", "s", None),
    ("s1", "1", "s_feedback", 0),
    ("s2", "1", "s_feedback", 1),
    ("clearance", "m", "clearance", None),
    ("reference_clearance", "m", "reference_clearance", None),
    ("slack", "1", "slack", None),
    ("q_cmd1", "rad", "diffik_reference", 0),
    ("q_cmd2", "rad", "diffik_reference", 1),
    ("v_cmd1", "rad/s", "diffik_reference", 2),
    ("v_cmd2", "rad/s", "diffik_reference", 3),
]


def arm_trace_columns(n: int) -> list[tuple]:
    """The traces files' (column, unit, trace, index) for a scenario that is
    not the paper's kind (n joints, or ellipsoid regions): one column per
    joint of every per-joint signal; x is in joint coordinates (psi = D)."""

    def joints(name, unit, trace, first=0):
        return [(name.format(j + 1), unit, trace, first + j) for j in range(n)]

    return [
        ("t", "s", "t", None),
        *joints("theta{}", "rad", "theta"),
        *joints("theta{}_dot", "rad/s", "theta_dot"),
        *joints("torque{}", "N m", "torque"),
        *joints("x{}", "rad", "x"),
        *joints("x{}_dot", "rad/s", "x_rate"),
        *joints("x_ref{}", "rad", "x_ref"),
        *joints("x_ref{}_dot", "rad/s", "x_ref_rate"),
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
    """The traces files' columns for a scenario: TRACE_COLUMNS for the
    paper's kind (two joints, elliptic regions), arm_trace_columns otherwise."""
    return TRACE_COLUMNS if scenario.planar_regions else arm_trace_columns(scenario.num_joints)


def write_traces_csv(path: Path, run: SimulationResult, trace_columns=None) -> Path:
    """The run's traces as CSV, one column per signal it has (a baseline logs
    no x, x_ref, s or tau), units in the header; ``trace_columns`` as
    trace_columns(scenario) gives them, or when None for as many joints as
    the run has (TRACE_COLUMNS for two, arm_trace_columns for any other)."""
    if trace_columns is None:
        n = run.traces["theta"].shape[1] if "theta" in run.traces else 2
        trace_columns = TRACE_COLUMNS if n == 2 else arm_trace_columns(n)
    columns, names = [], []
    for name, unit, trace, index in trace_columns:
        if trace not in run.traces:
            continue
        data = run.traces[trace]
        columns.append(data if index is None else data[:, index])
        names.append(f"{name} [{unit}]")
    header = ",".join(names)
    np.savetxt(
        path, np.column_stack(columns), delimiter=",", header=header, comments="", fmt="%.9g"
    )
    return path
