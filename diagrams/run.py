"""Simulate a Swerve diagram and summarise the run."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import GetIntegrationSchemes, ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from swerve.diagrams import budget
from swerve.diagrams.fitting import RegionChecks, check_regions, check_start
from swerve.diagrams.run_figures import finite_or_none, summarize
from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.summary import Summary
from swerve.diagrams.swerve_diagram import (
    DEFAULT_LOG_PERIOD,
    SwerveDiagram,
    check_log_period,
    clearance_along,
    make_swerve_diagram,
)
from swerve.systems.checks import ScenarioError, number

MAX_WALL_S = 120.0
"""s: a run still going after this much wall time is stopped as failed."""


DIVERGED_RATE = 1000.0
"""rad/s: a joint rate above max(this, 10 V_max) means the run has diverged."""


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
    """One run's record: its traces (arrays over ``traces["t"]``), its
    summary, what the checks before it measured of its regions
    (swerve.diagrams.fitting.RegionChecks: the guarantee, the coverage, a
    plane region's certified clearance), which a report reads instead of
    measuring again, and the scenario it ran."""

    traces: dict[str, np.ndarray]
    summary: Summary
    checks: RegionChecks | None = None
    scenario: Scenario | None = None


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
    checks = check_regions(scenario)
    simulator = Simulator(swerve.diagram)
    last: dict = {}
    failure, integ, wall = _advance(
        simulator, swerve, duration, integrator, accuracy, max_step, max_wall_s, last
    )
    result, message = _finish(swerve, simulator.get_context(), failure, integ, wall, last)
    result.checks = checks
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
    summary = Summary(**finite_or_none(summary.as_dict() | {"failure": message}))
    return SimulationResult(traces=traces, summary=summary, scenario=scenario), message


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
