"""Simulate a Swerve diagram and summarise the run."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.swerve_diagram import (
    DEFAULT_LOG_PERIOD,
    SwerveDiagram,
    clearance_along,
    make_swerve_diagram,
)
from swerve.systems.reference import reference_in_polar
from swerve.systems.region import psi_inverse

SETTLE_TOLERANCE = 0.01
"""rad: the arm has settled once every joint stays this close to the final reference."""

INTEGRATOR = "runge_kutta3"
ACCURACY = 1e-6
MAX_STEP = 5e-3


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
    state = traces.pop("state")
    traces["theta"] = state[:, :2]
    traces["theta_dot"] = state[:, 2:]
    traces["clearance"] = traces["clearance"][:, 0]
    traces["s"] = traces["s"][:, 0]
    traces["tau"] = traces["tau"][:, 0]
    return traces


def settle_time(t, theta, target, tolerance=SETTLE_TOLERANCE):
    """The first time after which every joint stays within ``tolerance`` of
    ``target`` to the end of the trace, or None if it never does."""
    err = np.max(np.abs(theta - target), axis=1)
    outside = np.nonzero(err > tolerance)[0]
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    return None if last == len(t) - 1 else float(t[last + 1])


def summarize(swerve: SwerveDiagram, traces, sim_wall_s: float) -> dict:
    """The run's figures (see the CLI's --json for their meaning)."""
    scenario = swerve.scenario
    t = traces["t"]
    rates = np.abs(traces["theta_dot"])
    max_rate = rates.max(axis=0)
    above = np.any(rates > scenario.vmax, axis=1)
    dt = np.diff(t, append=t[-1])
    path = scenario.path()
    region = scenario.region
    # The final reference: the last waypoint, deformed by psi^-1 like the rest.
    x_final, _, _ = reference_in_polar(region, path, path.end_time)
    target = psi_inverse(region, x_final)
    theta_r = np.array([path.value(ti) for ti in t])
    reference_clearance = clearance_along(swerve, theta_r)
    traces["reference_clearance"] = reference_clearance
    min_clearance = float(traces["clearance"].min())
    return {
        "variant": swerve.variant,
        "vmax": scenario.vmax,
        "gamma": list(scenario.gamma),
        "duration_s": float(t[-1]),
        "max_joint_rate": [float(v) for v in max_rate],
        "rate_violation": float(max(0.0, max_rate.max() - scenario.vmax)),
        "time_above_vmax_s": float(np.sum(dt[above])),
        "min_clearance_m": min_clearance,
        "reference_min_clearance_m": float(reference_clearance.min()),
        "collided": bool(min_clearance < 0.0),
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
    variant: str = "full",
    duration: float | None = None,
    log_period: float = DEFAULT_LOG_PERIOD,
    accuracy: float = ACCURACY,
    meshcat=None,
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
    simulator = Simulator(swerve.diagram)
    context = simulator.get_mutable_context()
    plant_context = swerve.plant.GetMyMutableContextFromRoot(context)
    swerve.plant.SetPositions(plant_context, swerve.arm, scenario.theta_initial())
    swerve.plant.SetVelocities(plant_context, swerve.arm, np.asarray(scenario.initial_theta_dot))
    integrator = simulator.get_mutable_integrator()
    # Error-controlled RK3: the time scales switch (beta_i, max(1, V/V_max)),
    # and error control places steps around those kinks.
    from pydrake.systems.analysis import ResetIntegratorFromFlags

    integrator = ResetIntegratorFromFlags(simulator, INTEGRATOR, MAX_STEP)
    integrator.set_target_accuracy(accuracy)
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
    if failure is None and not np.all(
        np.isfinite(context.get_continuous_state_vector().CopyToVector())
    ):
        failure = RuntimeError("the state became non-finite")
    result = SimulationResult(traces=traces, summary=summarize(swerve, traces, wall))
    if failure is not None:
        raise SimulationError(
            f"the {variant} run stopped at t = {context.get_time():.4f} s: {failure}", result
        )
    return result
