"""A run's figures, measured from its traces (swerve.diagrams.summary.Summary
documents each): the rates against V_max, the clearance refined between the
loggers' samples, the settle time, the path lengths, the controller's time.

summarize is what swerve.diagrams.run.simulate returns as the run's summary;
the measures (settle_time, time_above, refined_min_clearance,
reference_min_clearance) are plain functions of the traces, tested alone.
"""

from __future__ import annotations

import math

import numpy as np

from swerve.diagrams import budget
from swerve.diagrams.planning import limit_violation
from swerve.diagrams.summary import Summary
from swerve.diagrams.swerve_diagram import (
    ClearanceScratch,
    SwerveDiagram,
    arm_reach,
)
from swerve.systems.plane import guarantee
from swerve.systems.reference import reference_terms
from swerve.systems.scaling import governed_capped_scale
from swerve.urdf import TIP_FRAME

REFERENCE_RESOLUTION = 1e-3
"""m: the undeformed reference is posed so densely that no point of the arm
moves more than this between two poses; local minima below it are then
refined, so a collision between poses is not missed."""


_REFERENCE_MIN_CLEARANCE: dict = {}  # per geometry and reference

SETTLE_TOLERANCE = 0.01
"""rad: the arm has settled once every joint stays this close to the final reference."""


GOAL_TOLERANCE = 0.05
"""rad: the arm has reached the goal once every joint stays this close to the
final reference (the bench's success threshold, and time to goal's)."""


def settle_time(t, theta, target, tolerance=SETTLE_TOLERANCE):
    """The first time after which every joint stays within ``tolerance`` of
    ``target`` to the end of the trace, or None if it never does.

    The crossing is interpolated linearly between samples, so the answer does
    not depend on how coarsely the integrator's steps sampled it.
    """
    err = np.max(np.abs(theta - target), axis=1)
    outside = np.nonzero(err > tolerance)[0]
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(t) - 1:
        return None
    e0, e1 = err[last], err[last + 1]
    return float(t[last] + (t[last + 1] - t[last]) * (e0 - tolerance) / (e0 - e1))


def time_above(t, values, limit):
    """How long |values| (any column) is above ``limit``, with each crossing
    interpolated linearly between samples."""
    excess = np.max(np.abs(values), axis=1) - limit
    above = excess > 0
    total = 0.0
    for i in range(len(t) - 1):
        e0, e1, dt = excess[i], excess[i + 1], t[i + 1] - t[i]
        if above[i] and above[i + 1]:
            total += dt
        elif above[i] != above[i + 1]:
            total += dt * max(e0, e1) / abs(e1 - e0)
    return float(total)


def _minimum_on(f, lo: float, hi: float) -> float:
    """The minimum of f on [lo, hi] (bounded Brent search, the ends counted)."""
    from scipy.optimize import minimize_scalar

    found = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9})
    return min(f(lo), f(hi), float(found.fun))


def reference_min_clearance(swerve: SwerveDiagram, t_end: float) -> float:
    """The minimum clearance of the scenario's reference (undeformed theta_r)
    over [0, t_end], to within the query's own tolerance.

    Each segment of the piecewise-linear reference is posed so densely that no
    point of the arm moves more than REFERENCE_RESOLUTION between two poses
    (the arm's reach bounds how far a joint step moves it), and every local
    minimum below that resolution is refined by a bounded search, so a
    short collision between poses is not missed. It depends only on the
    geometry and the reference, so it is measured once per scenario.
    """
    sc = swerve.scenario
    key = (
        sc.arm.key(),
        tuple(o.key() for o in sc.obstacles),
        tuple(sc.reference.times),
        tuple(map(tuple, sc.reference.waypoints)),
        t_end,
    )
    if key in _REFERENCE_MIN_CLEARANCE:
        return _REFERENCE_MIN_CLEARANCE[key]
    path = sc.path()
    lipschitz = 2.0 * arm_reach(swerve)  # m of arm motion per rad of |d theta|_1
    knots = [0.0, *[t for t in path.times if 0.0 < t < t_end], t_end]
    best = math.inf
    scratch = ClearanceScratch(swerve)
    for t0, t1 in zip(knots, knots[1:], strict=False):
        if t1 <= t0:
            continue
        move = float(np.abs(path.value(t1) - path.value(t0)).sum())
        n = max(2, math.ceil(lipschitz * move / REFERENCE_RESOLUTION) + 1)
        times = np.linspace(t0, t1, n)
        values = np.array([scratch(path.value(t)) for t in times])
        best = min(best, float(values.min()))
        step = lipschitz * move / (n - 1)
        for i in range(len(values)):
            left, right = values[max(i - 1, 0)], values[min(i + 1, n - 1)]
            if values[i] <= left and values[i] <= right and values[i] < best + step:
                lo, hi = times[max(i - 1, 0)], times[min(i + 1, n - 1)]
                best = min(best, _minimum_on(lambda t: scratch(path.value(t)), lo, hi))
        budget.check("measuring the reference's clearance")
    if len(_REFERENCE_MIN_CLEARANCE) >= 64:
        _REFERENCE_MIN_CLEARANCE.clear()
    _REFERENCE_MIN_CLEARANCE[key] = best
    return best


def _hermite(t0, t1, q0, q1, v0, v1, t):
    """The cubic Hermite interpolant of positions q with rates v at t in [t0, t1]."""
    h = t1 - t0
    u = (t - t0) / h
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    return h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1


def refined_min_clearance(swerve: SwerveDiagram, t, theta, theta_dot, clearance) -> float:
    """The run's minimum clearance between its samples, not only at them.

    The loggers sample at the integrator's step ends, and a minimum between
    two steps is missed by up to the clearance's curvature times the step
    squared. Around each sampled local minimum within 1 mm of the lowest, the
    pose is interpolated (cubic Hermite in theta, theta_dot: the steps' own
    accuracy) and the clearance minimised by a bounded search.
    """
    if len(t) < 3:
        return float(clearance.min())
    scratch = ClearanceScratch(swerve)
    best = float(clearance.min())
    candidates = [
        i
        for i in range(len(t))
        if clearance[i] <= best + 1e-3
        and clearance[i] <= clearance[max(i - 1, 0)]
        and clearance[i] <= clearance[min(i + 1, len(t) - 1)]
    ]
    for i in candidates[:50]:
        for a, b in ((max(i - 1, 0), i), (i, min(i + 1, len(t) - 1))):
            if t[b] <= t[a]:
                continue

            def at(ti, a=a, b=b):
                q = _hermite(t[a], t[b], theta[a], theta[b], theta_dot[a], theta_dot[b], ti)
                return scratch(q)

            best = min(best, _minimum_on(at, t[a], t[b]))
    return best


def finite_or_none(value):
    """The summary as JSON takes: non-finite floats become None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list):
        return [finite_or_none(v) for v in value]
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    return value


def _with_last(traces, last):
    """The finite samples of a run, with the state a failed run stopped at
    (``last``: t, theta, theta_dot) appended where no logger sampled it."""
    finite = np.all(np.isfinite(np.column_stack([traces["theta"], traces["theta_dot"]])), axis=1)
    traces = {name: value[finite] for name, value in traces.items()}
    t, theta, theta_dot = traces["t"], traces["theta"], traces["theta_dot"]
    if last and np.all(np.isfinite(last["theta"])) and np.all(np.isfinite(last["theta_dot"])):
        if len(t) == 0 or last["t"] > t[-1]:
            t = np.append(t, last["t"])
            theta = np.vstack([theta, last["theta"]])
            theta_dot = np.vstack([theta_dot, last["theta_dot"]])
    return traces, t, theta, theta_dot


def _peak(traces, name):
    data = traces.get(name)
    return [float(v) for v in np.abs(data).max(axis=0)] if data is not None and len(data) else None


def _variant_figures(swerve: SwerveDiagram, traces) -> dict:
    """The figures of one kind of controller: the CBF-QP's program counts,
    the governed barrier's cap."""
    figures = {}
    if "slack" in traces and len(traces["slack"]):
        # The CBF-QP baseline: how often the barrier had to be relaxed.
        figures["cbf_relaxed_share"] = float(np.mean(traces["slack"] > 0.0))
    counts = getattr(swerve.blocks.get("controller"), "qp_counts", None)
    if counts is not None and counts["solved"]:
        # Every evaluation's program, not only the logged steps': how many were
        # posed, how many the nominal command met, how many needed the
        # relaxation, and how many of those the solver failed on (the nominal
        # command passed unfiltered).
        for name in ("nominal", "relaxed", "failed"):
            figures[f"cbf_qp_{name}_evaluations"] = counts[name]
        figures["cbf_qp_evaluations"] = counts["solved"]
    if swerve.spec.governed:
        # sigma reaches its cap only through model error or discretisation.
        capped = governed_capped_scale(q=swerve.scenario.control.governor_q)
        s_feedback = traces["s_feedback"]
        figures["governor_capped"] = bool(
            len(s_feedback) and s_feedback[:, 0].max() >= capped * (1 - 1e-9)
        )
    return figures


def summarize(
    swerve: SwerveDiagram, traces, sim_wall_s: float, last: dict | None = None
) -> Summary:
    """The run's figures (swerve.diagrams.summary.Summary documents each).

    ``last``: the state a failed run stopped at (t, theta, theta_dot), which
    the figures include even where no logger sampled it. Figures that a run
    too short to have any finite sample cannot give are None.
    """
    scenario, control = swerve.scenario, swerve.scenario.control
    path, transform = scenario.path(), scenario.transform()
    traces, t, theta, theta_dot = _with_last(traces, last)
    # The final reference: the last waypoint, deformed by psi^-1 like the rest.
    target = transform.inverse(
        reference_terms(transform, path, path.end_time)[: scenario.num_joints]
    )
    figures = _settings_figures(swerve, target, sim_wall_s)
    if len(t) == 0:
        return Summary(**figures)
    rates = np.abs(theta_dot)
    max_rate = rates.max(axis=0)
    clearance = traces["clearance"]
    min_clearance = (
        refined_min_clearance(swerve, traces["t"], traces["theta"], traces["theta_dot"], clearance)
        if len(clearance)
        else None
    )
    # How deep the arm got into S1 (r / mu(phi) < 1 inside), where psi is
    # singular and the time scales blow up.
    s1_margin = min(transform.s1_ratio(q)[0] for q in theta)
    s = traces.get("s")
    figures |= {
        "duration_s": float(t[-1]),
        "max_joint_rate": [float(v) for v in max_rate],
        "rate_violation": float(max(0.0, max_rate.max() - control.vmax)),
        "time_above_vmax_s": time_above(t, rates, control.vmax),
        "min_clearance_m": min_clearance,
        "reference_min_clearance_m": reference_min_clearance(swerve, float(t[-1])),
        "collided": bool(min_clearance is not None and min_clearance < 0.0),
        "entered_s1": bool(s1_margin < 1.0),
        "min_r_over_mu": float(s1_margin),
        "joint_limit_violation": limit_violation(swerve.plant, np.asarray(theta)),
        "region_guarantee": guarantee(scenario.regions),
        "settle_time_s": settle_time(t, theta, target),
        "final_error_rad": float(np.max(np.abs(theta[-1] - target))),
        "max_s": float(s.max()) if s is not None and len(s) else None,
        "max_s_feedback": _peak(traces, "s_feedback"),
        "peak_torque_nm": _peak(traces, "torque"),
        "time_to_goal_s": settle_time(t, theta, target, GOAL_TOLERANCE),
        "joint_path_rad": float(np.linalg.norm(np.diff(theta, axis=0), axis=1).sum()),
        "tip_path_m": tip_path_length(swerve, theta),
    }
    figures |= _controller_times(swerve)
    return Summary(**(figures | _variant_figures(swerve, traces)))


def _settings_figures(swerve: SwerveDiagram, target, sim_wall_s: float) -> dict:
    """The figures every summary has, a run's samples or not: the settings
    and the final reference."""
    control = swerve.scenario.control
    return {
        "variant": swerve.variant,
        "vmax": control.vmax,
        "gamma": list(control.gamma),
        "controller": "continuous"
        if control.period is None
        else f"digital, {control.period:g} s zero-order hold",
        "control_period_s": control.period,
        "final_reference_rad": [float(v) for v in target],
        "sim_wall_s": float(sim_wall_s),
    }


def tip_path_length(swerve: SwerveDiagram, theta) -> float:
    """The length of the path of the arm's tip (the scene's tip frame), m."""
    plant = swerve.plant
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName(TIP_FRAME, swerve.arm)
    points = []
    for q in theta:
        plant.SetPositions(context, swerve.arm, q)
        points.append(frame.CalcPoseInWorld(context).translation())
    return float(np.linalg.norm(np.diff(np.asarray(points), axis=0), axis=1).sum())


def _controller_times(swerve: SwerveDiagram) -> dict:
    """The controller's time per control update, us (median and 99th
    percentile), where the run timed it: each differential-IK solve for
    diffik, each evaluation of the torque for the others."""
    block = swerve.blocks.get("velocity_integrator") or swerve.blocks.get("controller_timer")
    durations = getattr(block, "durations", None)
    if not durations or "controller_timer" not in swerve.blocks:
        return {}
    micro = 1e6 * np.asarray(durations)
    return {
        "controller_time_median_us": float(np.median(micro)),
        "controller_time_p99_us": float(np.percentile(micro, 99)),
    }
