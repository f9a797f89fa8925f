"""Simulate a Swerve diagram and summarise the run."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import GetIntegrationSchemes, ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from swerve.diagrams import budget
from swerve.diagrams.fitting import check_regions, check_start
from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.summary import Summary
from swerve.diagrams.swerve_diagram import (
    DEFAULT_LOG_PERIOD,
    ClearanceScratch,
    SwerveDiagram,
    arm_reach,
    check_log_period,
    clearance_along,
    make_swerve_diagram,
)
from swerve.systems.checks import ScenarioError, number
from swerve.systems.plane import guarantee
from swerve.systems.reference import reference_terms
from swerve.systems.scaling import governed_capped_scale
from swerve.urdf import TIP_FRAME

MAX_WALL_S = 120.0
"""s: a run still going after this much wall time is stopped as failed."""

REFERENCE_RESOLUTION = 1e-3
"""m: the undeformed reference is posed so densely that no point of the arm
moves more than this between two poses; local minima below it are then
refined, so a collision between poses is not missed."""

DIVERGED_RATE = 1000.0
"""rad/s: a joint rate above max(this, 10 V_max) means the run has diverged."""

SETTLE_TOLERANCE = 0.01
"""rad: the arm has settled once every joint stays this close to the final reference."""

GOAL_TOLERANCE = 0.05
"""rad: the arm has reached the goal once every joint stays this close to the
final reference (the bench's success threshold, and time to goal's)."""

INTEGRATOR = "runge_kutta3"
FIXED_STEP_INTEGRATORS = ("explicit_euler", "runge_kutta2", "semi_explicit_euler")
ACCURACY = 1e-4
MAX_STEP = 0.05
"""Error-controlled RK3 (Drake's default integrator) at accuracy 1e-4: the
closed loop is smooth and not stiff (error poles -10 and -20 per unit tau_i),
with kinks where beta_i and max(1, V / V_max) switch, around which error
control shortens the steps. Against a run at accuracy 1e-8 it keeps the
summary within 5e-4 rad/s (peak rates), 1e-5 m (clearance) and 5 ms (settle
time); `python -m benchmarks` measures it again."""


class SimulationError(RuntimeError):
    """A run that stopped early; ``result`` holds the traces up to the failure."""

    def __init__(self, message: str, result: SimulationResult):
        super().__init__(message)
        self.result = result


@dataclasses.dataclass
class SimulationResult:
    """Traces (arrays over ``traces["t"]``) and the summary of one run."""

    traces: dict[str, np.ndarray]
    summary: Summary


def _collect(swerve: SwerveDiagram, context) -> dict[str, np.ndarray]:
    """The loggers' samples as arrays over ``t`` (cut to the samples every
    logger has, so a run stopped mid-step gives aligned rows)."""
    traces = {}
    for name, logger in swerve.loggers.items():
        log = logger.FindLog(context)
        if "t" not in traces:
            traces["t"] = log.sample_times().copy()
        traces[name] = log.data().T.copy()
    n = min(len(v) for v in traces.values())
    traces = {name: value[:n] for name, value in traces.items()}
    for stacked, (value, rate) in (
        ("state", ("theta", "theta_dot")),
        ("x_state", ("x", "x_rate")),
        ("desired_state", ("x_ref", "x_ref_rate")),
    ):
        if stacked in traces:  # a baseline logs no x or x_ref
            data = traces.pop(stacked)
            half = data.shape[1] // 2
            traces[value], traces[rate] = data[:, :half], data[:, half:]
    for scalar in ("clearance", "s", "tau", "slack"):
        if scalar in traces:
            traces[scalar] = traces[scalar][:, 0]
    return traces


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


def _make_monitor(swerve: SwerveDiagram, max_wall_s: float, last: dict):
    """A simulator monitor that stops a run that has failed for good: a
    non-finite state, joint rates that diverge (above max(DIVERGED_RATE,
    10 V_max)), the arm at the singular radius of nu deep in S1
    (r = k mu (1 - pi / (2 a2)), where psi stops being defined), or more than
    ``max_wall_s`` of wall time (or the command's budget, if it ends sooner).
    It records the state it stopped at in ``last`` (t, theta, theta_dot), which
    the summary includes: the loggers may not have sampled it."""
    plant, arm = swerve.plant, swerve.arm
    transform = swerve.scenario.transform()
    uses_psi = swerve.spec.baseline is None  # the baselines do not use psi
    # Each region's singular radius of nu, r / mu = k (1 - pi / (2 a2)); the
    # run stops within 1 % of it, and always inside S1 (r / mu < 1), which a
    # k near 1 would otherwise put the 1 % beyond.
    singular = [r.k * (1.0 - math.pi / (2.0 * r.a2)) for r in transform.regions]
    stop_at = [min(1.01 * s, 0.5 * (1.0 + s)) for s in singular]
    diverged = max(DIVERGED_RATE, 10.0 * swerve.scenario.control.vmax)
    start = time.perf_counter()
    # Within a command's budget, leave time to summarise and write the run.
    left = budget.remaining()
    wall = min(max_wall_s, max(0.5 * left, left - 30.0))

    def failed(context, theta, theta_dot, message):
        last.update(t=context.get_time(), theta=theta, theta_dot=theta_dot)
        return EventStatus.Failed(None, message)

    def monitor(context):
        state = context.get_continuous_state_vector().CopyToVector()
        plant_context = plant.GetMyContextFromRoot(context)
        theta = plant.GetPositions(plant_context, arm)
        theta_dot = plant.GetVelocities(plant_context, arm)
        if not np.all(np.isfinite(state)):
            return failed(
                context, theta, theta_dot, f"the state became non-finite: {state.tolist()}"
            )
        if np.max(np.abs(theta_dot)) > diverged:
            return failed(
                context,
                theta,
                theta_dot,
                f"the joint rates diverged: theta_dot = {theta_dot.round(1).tolist()} rad/s, "
                f"above {diverged:g} rad/s",
            )
        ratio, i = transform.s1_ratio(theta)
        if uses_psi and ratio <= stop_at[i]:
            where = f"S1 of regions[{i}]" if len(singular) > 1 else "S1"
            return failed(
                context,
                theta,
                theta_dot,
                f"the arm reached theta = {theta.round(4).tolist()}, deep inside {where} "
                f"(r / mu = {ratio:.3f}; psi is singular at {singular[i]:.3f})",
            )
        if time.perf_counter() - start > wall:
            return failed(context, theta, theta_dot, _out_of_time(wall, max_wall_s))
        return EventStatus.Succeeded()

    return monitor


def _out_of_time(wall: float, max_wall_s: float) -> str:
    """Why a run that took more than ``wall`` s stopped: its own max_wall_s,
    or the command's budget (then spent: the command stops after this run,
    see budget.check)."""
    if wall == max_wall_s:
        return f"the run took more than {wall:g} s of wall time (max_wall_s)"
    budget.mark_spent()
    return f"the run took more than the command's wall-time budget ({budget.limit():g} s)"


INTEGRATORS = tuple(GetIntegrationSchemes())
"""The integrators Drake's ResetIntegratorFromFlags knows, by name."""


def check_run_arguments(
    scenario: Scenario,
    *,
    duration: float | None,
    log_period: float,
    integrator: str,
    accuracy: float,
    max_step: float,
    max_wall_s: float,
) -> float:
    """Checks simulate()'s arguments (BOUNDS in swerve.systems.checks);
    returns the duration. Raises ScenarioError (a ValueError) naming the one
    that is refused."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError("scenario", type(scenario).__name__, "must be a Scenario")
    duration = number("duration", scenario.duration if duration is None else duration, low=0)
    check_log_period(log_period, duration)
    if integrator not in INTEGRATORS:
        raise ScenarioError("integrator", integrator, f"must be one of {', '.join(INTEGRATORS)}")
    number("accuracy", accuracy, low=0)
    number("max_step", max_step, low=0)
    number("max_wall_s", max_wall_s, low=0)
    return duration


def configure_integrator(simulator, name=INTEGRATOR, accuracy=ACCURACY, max_step=MAX_STEP):
    """Sets the simulator's integrator: Drake's name for it (as
    ResetIntegratorFromFlags takes it), target accuracy (error-controlled
    integrators) and maximum step, s."""
    integrator = ResetIntegratorFromFlags(simulator, name, max_step)
    if name in FIXED_STEP_INTEGRATORS:
        return integrator  # steps of max_step, no error control
    integrator.set_target_accuracy(accuracy)
    return integrator


_REFERENCE_MIN_CLEARANCE: dict = {}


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


def _finite_or_none(value):
    """The summary as JSON takes: non-finite floats become None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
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


def limit_violation(swerve: SwerveDiagram, theta) -> float:
    """How far the traces went past the arm's position limits, rad."""
    from swerve.diagrams.planning import limit_violation as past_limits

    return past_limits(swerve.plant, np.asarray(theta))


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
        "joint_limit_violation": limit_violation(swerve, theta),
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


# Errors with which a run fails (Drake reports integrator and monitor failures
# as RuntimeError; the math raises ValueError or ArithmeticError on values it
# cannot take); anything else is a defect and propagates.
RUN_FAILURES = (RuntimeError, ValueError, ArithmeticError)


def simulate(
    scenario: Scenario = PAPER,
    *,
    variant: str | None = None,
    duration: float | None = None,
    log_period: float = DEFAULT_LOG_PERIOD,
    integrator: str = INTEGRATOR,
    accuracy: float = ACCURACY,
    max_step: float = MAX_STEP,
    meshcat=None,
    max_wall_s: float = MAX_WALL_S,
    time_controller: bool = False,
) -> SimulationResult:
    """Builds the diagram for ``scenario`` and ``variant``, simulates it and
    returns its traces and summary. With a ``meshcat``, the run is recorded
    and the recording published there, to replay (e.g. ``meshcat.StaticHtml()``).
    With ``time_controller``, the summary gives the controller's time per
    evaluation (controller_time_median_us, controller_time_p99_us).

    Raises:
        ScenarioError: an argument out of its range (BOUNDS), or a scenario
            the models refuse (e.g. the arm starts in collision); nothing ran.
        SimulationError: the run failed anywhere (in Initialize, while
            advancing, or in post-processing): a non-finite or diverging
            state, the arm deep in S1, the integrator, or the wall time. Its
            ``result`` holds the traces up to that point and their summary.
    """
    duration = check_run_arguments(
        scenario,
        duration=duration,
        log_period=log_period,
        integrator=integrator,
        accuracy=accuracy,
        max_step=max_step,
        max_wall_s=max_wall_s,
    )
    swerve = make_swerve_diagram(
        scenario,
        variant=variant,
        meshcat=meshcat,
        log_period=log_period,
        time_controller=time_controller,
    )
    check_start(swerve)
    check_regions(scenario)
    simulator = Simulator(swerve.diagram)
    last: dict = {}
    failure, integ, wall = _advance(
        simulator, swerve, duration, integrator, accuracy, max_step, max_wall_s, last
    )
    result, message = _finish(swerve, simulator.get_context(), failure, integ, wall, last)
    if message is not None:
        raise SimulationError(message, result)
    return result


def _finish(swerve, context, failure, integ, wall, last):
    """The run's traces and summary, and the failure message (None: it ran)."""
    scenario = swerve.scenario
    where = f"the {swerve.variant} run stopped at t = {context.get_time():.4f} s"
    try:
        for visualizer in swerve.visualizers:
            visualizer.PublishRecording()
        traces = _collect(swerve, context)
        # The reference followed exactly, posed at the run's sample times.
        path = scenario.path()
        traces["reference_clearance"] = clearance_along(
            swerve, [path.value(ti) for ti in traces["t"]]
        )
        summary = summarize(swerve, traces, wall, last if failure is not None else None)
        if integ is not None:
            summary = dataclasses.replace(
                summary,
                steps=int(integ.get_num_steps_taken()),
                derivative_evaluations=int(integ.get_num_derivative_evaluations()),
            )
    except RUN_FAILURES as err:
        budget.raise_if_signalled()
        if failure is None:
            where = f"the {swerve.variant} run's post-processing failed"
            failure = err
        traces = _collect(swerve, context)
        traces.setdefault("reference_clearance", np.full(len(traces["t"]), np.nan))
        summary = Summary(variant=swerve.variant, vmax=scenario.control.vmax)
    message = None if failure is None else f"{where}: {failure}"
    summary = Summary(**_finite_or_none(summary.as_dict() | {"failure": message}))
    return SimulationResult(traces=traces, summary=summary), message


def _advance(simulator, swerve, duration, integrator, accuracy, max_step, max_wall_s, last):
    """Sets the initial state and runs to ``duration``; returns (the failure
    or None, the integrator, the wall time of AdvanceTo)."""
    context = simulator.get_mutable_context()
    failure, integ = None, None
    start = time.perf_counter()
    try:
        plant_context = swerve.plant.GetMyMutableContextFromRoot(context)
        swerve.plant.SetPositions(plant_context, swerve.arm, swerve.scenario.theta_initial())
        swerve.plant.SetVelocities(plant_context, swerve.arm, swerve.scenario.theta_dot_initial())
        integ = configure_integrator(simulator, integrator, accuracy, max_step)
        simulator.set_monitor(_make_monitor(swerve, max_wall_s, last))
        simulator.Initialize()
        for visualizer in swerve.visualizers:
            visualizer.StartRecording()
        start = time.perf_counter()
        simulator.AdvanceTo(duration)
    except RUN_FAILURES as err:
        budget.raise_if_signalled()
        failure = err
    return failure, integ, time.perf_counter() - start
