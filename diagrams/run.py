"""Simulate a Swerve diagram and summarise the run."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.swerve_diagram import (
    DEFAULT_LOG_PERIOD,
    SwerveDiagram,
    check_start,
    clearance_along,
    make_swerve_diagram,
)
from swerve.systems.reference import reference_terms
from swerve.systems.region import mu, psi0, psi_inverse

MAX_WALL_S = 120.0
"""s: a run still going after this much wall time is stopped as failed."""

REFERENCE_GRID = 1e-3
"""s: where the undeformed reference's clearance is measured for the summary."""

SETTLE_TOLERANCE = 0.01
"""rad: the arm has settled once every joint stays this close to the final reference."""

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
    summary: dict


def _collect(swerve: SwerveDiagram, context) -> dict[str, np.ndarray]:
    traces = {}
    for name, logger in swerve.loggers.items():
        log = logger.FindLog(context)
        if "t" not in traces:
            traces["t"] = log.sample_times().copy()
        traces[name] = log.data().T.copy()
    n = len(traces["t"])
    for name in swerve.loggers:
        traces[name] = traces[name][:n]
    for stacked, (value, rate) in (
        ("state", ("theta", "theta_dot")),
        ("x_state", ("x", "x_rate")),
        ("desired_state", ("x_ref", "x_ref_rate")),
    ):
        data = traces.pop(stacked)
        traces[value], traces[rate] = data[:, :2], data[:, 2:]
    traces["clearance"] = traces["clearance"][:, 0]
    traces["s"] = traces["s"][:, 0]
    traces["tau"] = traces["tau"][:, 0]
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


def _make_monitor(swerve: SwerveDiagram, max_wall_s: float):
    """A simulator monitor that stops a run that has failed for good: a
    non-finite state, the arm at the singular radius of nu deep in S1
    (r = k mu (1 - pi / (2 a2)), where psi stops being defined), or more than
    ``max_wall_s`` of wall time."""
    region, plant, arm = swerve.scenario.region, swerve.plant, swerve.arm
    singular = region.k * (1.0 - math.pi / (2.0 * region.a2))
    start = time.perf_counter()

    def monitor(context):
        state = context.get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(state)):
            return EventStatus.Failed(None, f"the state became non-finite: {state.tolist()}")
        theta = plant.GetPositions(plant.GetMyContextFromRoot(context), arm)
        phi, r = psi0(region, theta)
        if r <= 1.01 * singular * mu(region, phi):
            return EventStatus.Failed(
                None,
                f"the arm reached theta = {theta.round(4).tolist()}, deep inside S1 "
                f"(r / mu = {r / mu(region, phi):.3f}; psi is singular at {singular:.3f})",
            )
        if time.perf_counter() - start > max_wall_s:
            return EventStatus.Failed(
                None, f"the run took more than {max_wall_s:g} s of wall time (max_wall_s)"
            )
        return EventStatus.Succeeded()

    return monitor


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


def reference_min_clearance(swerve: SwerveDiagram, t_end: float) -> float:
    """The scenario's reference (undeformed theta_r) posed on a uniform
    millisecond grid up to ``t_end``, its minimum clearance.

    It depends only on the geometry and the reference, not on the variant or
    the controller, so it is measured once per scenario and remembered.
    """
    sc = swerve.scenario
    key = (
        sc.arm_url,
        sc.link_radius,
        tuple(sc.obstacle_center),
        sc.obstacle_radius,
        tuple(sc.reference_times),
        tuple(map(tuple, sc.reference_waypoints)),
        t_end,
    )
    if key not in _REFERENCE_MIN_CLEARANCE:
        path = sc.path()
        grid = np.union1d(np.arange(0.0, t_end, REFERENCE_GRID), [t_end, *path.times])
        poses = [path.value(ti) for ti in grid[grid <= t_end]]
        if len(_REFERENCE_MIN_CLEARANCE) >= 64:
            _REFERENCE_MIN_CLEARANCE.clear()
        _REFERENCE_MIN_CLEARANCE[key] = float(clearance_along(swerve, poses).min())
    return _REFERENCE_MIN_CLEARANCE[key]


def summarize(swerve: SwerveDiagram, traces, sim_wall_s: float) -> dict:
    """The run's figures (see the CLI's --json for their meaning)."""
    scenario = swerve.scenario
    path = scenario.path()
    # A failed run's last samples may be non-finite: the figures are of the rest.
    finite = np.all(np.isfinite(np.column_stack([traces["theta"], traces["theta_dot"]])), axis=1)
    traces = {name: value[finite] for name, value in traces.items()}
    t = traces["t"]
    rates = np.abs(traces["theta_dot"])
    max_rate = rates.max(axis=0)
    region = scenario.region
    # The final reference: the last waypoint, deformed by psi^-1 like the rest.
    target = psi_inverse(region, reference_terms(region, path, path.end_time)[:2])
    min_clearance = float(traces["clearance"].min())
    # How deep the arm got into S1 (r / mu(phi) < 1 inside), where psi is
    # singular and the time scales blow up.
    polar = [psi0(region, q) for q in traces["theta"]]
    s1_margin = min(r / mu(region, phi) for phi, r in polar)
    return {
        "variant": swerve.variant,
        "vmax": scenario.vmax,
        "gamma": list(scenario.gamma),
        "controller": "continuous"
        if scenario.control_period is None
        else f"digital, {scenario.control_period:g} s zero-order hold",
        "control_period_s": scenario.control_period,
        "duration_s": float(t[-1]),
        "max_joint_rate": [float(v) for v in max_rate],
        "rate_violation": float(max(0.0, max_rate.max() - scenario.vmax)),
        "time_above_vmax_s": time_above(t, rates, scenario.vmax),
        "min_clearance_m": min_clearance,
        "reference_min_clearance_m": reference_min_clearance(swerve, float(t[-1])),
        "collided": bool(min_clearance < 0.0),
        "entered_s1": bool(s1_margin < 1.0),
        "min_r_over_mu": float(s1_margin),
        "settle_time_s": settle_time(t, traces["theta"], target),
        "final_reference_rad": [float(v) for v in target],
        "final_error_rad": float(np.max(np.abs(traces["theta"][-1] - target))),
        "max_s": float(traces["s"].max()),
        "max_s_feedback": [float(v) for v in traces["s_feedback"].max(axis=0)],
        "peak_torque_nm": [float(v) for v in np.abs(traces["torque"]).max(axis=0)],
        "sim_wall_s": float(sim_wall_s),
    }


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
) -> SimulationResult:
    """Builds the diagram for ``scenario`` and ``variant``, simulates it and
    returns its traces and summary. With a ``meshcat``, the run is recorded
    and the recording published there, to replay (e.g. ``meshcat.StaticHtml()``).

    Raises:
        SimulationError: the state went non-finite or the integrator failed;
            its ``result`` holds the traces up to that point.
    """
    duration = scenario.duration if duration is None else duration
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a finite number > 0 (s), got {duration!r}")
    swerve = make_swerve_diagram(scenario, variant=variant, meshcat=meshcat, log_period=log_period)
    variant = swerve.variant
    check_start(swerve)
    simulator = Simulator(swerve.diagram)
    context = simulator.get_mutable_context()
    plant_context = swerve.plant.GetMyMutableContextFromRoot(context)
    swerve.plant.SetPositions(plant_context, swerve.arm, scenario.theta_initial())
    swerve.plant.SetVelocities(plant_context, swerve.arm, np.asarray(scenario.initial_theta_dot))
    configure_integrator(simulator, integrator, accuracy, max_step)
    simulator.set_monitor(_make_monitor(swerve, max_wall_s))
    simulator.Initialize()
    if swerve.visualizer is not None:
        swerve.visualizer.StartRecording()
    start = time.perf_counter()
    failure = None
    try:
        simulator.AdvanceTo(duration)
    except RuntimeError as err:
        failure = err
    wall = time.perf_counter() - start
    if swerve.visualizer is not None:
        swerve.visualizer.PublishRecording()
    traces = _collect(swerve, context)
    # The reference followed exactly, posed at the run's sample times.
    path = scenario.path()
    traces["reference_clearance"] = clearance_along(swerve, [path.value(ti) for ti in traces["t"]])
    result = SimulationResult(traces=traces, summary=summarize(swerve, traces, wall))
    result.summary["failure"] = None
    if failure is not None:
        message = f"the {variant} run stopped at t = {context.get_time():.4f} s: {failure}"
        result.summary["failure"] = message
        raise SimulationError(message, result)
    return result
