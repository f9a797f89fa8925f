"""Swerve's benchmarks: ``python -m benchmarks [--runs N] [--json]``, from the repository root.

Measures in one run:
- import and diagram-build time;
- ``AdvanceTo`` over 6 s simulated for a baseline (the same URDF plant and
  SceneGraph, one trivial Python PD LeafSystem, the same integrator and the
  same per-step logging of state, torque and clearance) and for the paper's
  diagram in each variant, continuous and digital (1 ms and 5 ms): median and
  spread of N runs, steps taken, derivative evaluations;
- one controller evaluation (every block from plant state to torque) and each
  block alone, in microseconds;
- the spatial arm's and the Panda's own scenarios (ARMS; the Panda needs the
  robots extra, and is skipped with the reason without it): one controller
  evaluation, one diagram derivative, and AdvanceTo's simulated/wall ratio;
- the goals (TARGETS), each met or not in this run;
- the summary of the fast configuration against a tight-tolerance reference
  run (accuracy 1e-8, steps of at most 1 ms), with the tolerance it must meet;
- a peer: the same closed loop hand-rolled in NumPy and SciPy
  (benchmarks/scipy_peer.py, solve_ivp RK23), timed beside the rest and its
  summary checked against the same reference run.

Timings are for reading, not for asserting: nothing here fails on speed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

TARGETS = {
    "full_over_peer": ("<=", 2.5),
    "governed_over_peer": ("<=", 2.5),
    "controller_eval_us": ("<=", 25.0),
    "digital_1ms_over_baseline": ("<=", 12.0),
    "panda_governed_controller_eval_us": ("<=", 100.0),
    "panda_simulated_over_wall": (">=", 1.0),
}
"""The speed goals (docs/performance.md), each measured in one run: (the
direction that meets it, the bound)."""

ARMS = {"spatial arm": "scenarios/spatial_arm.toml", "Panda": "scenarios/panda.toml"}
"""The n-joint scenarios measured beside the paper's arm: the controller's
evaluation and the simulated/wall ratio of their own runs."""

# The summary figures compared against the reference run, and how close they must be.
TOLERANCES = {
    "max_joint_rate": 1e-3,  # rad/s
    "min_clearance_m": 1e-5,  # m
    "settle_time_s": 5e-3,  # s
    "time_above_vmax_s": 2e-3,  # s
    "final_error_rad": 1e-6,  # rad
}


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _spread(values):
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "runs": len(values),
    }


def measure_import(runs: int = 3) -> dict:
    """Seconds to import pydrake and swerve in a fresh interpreter."""
    code = (
        "import time; t = time.perf_counter(); import swerve.diagrams; "
        "print(time.perf_counter() - t)"
    )
    times = [
        float(
            subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True
            ).stdout
        )
        for _ in range(runs)
    ]
    return _spread(times)


def measure_build(runs: int) -> dict:
    from swerve.diagrams import PAPER, make_swerve_diagram

    times = []
    for _ in range(runs):
        t = time.perf_counter()
        make_swerve_diagram(PAPER, variant="full")
        times.append(time.perf_counter() - t)
    return _spread(times)


def make_baseline():
    """The paper's plant and SceneGraph driven by one trivial Python PD
    LeafSystem, with the same per-step logging of state, torque and clearance.

    The PD tracks the paper's reference (38) mirrored to theta1 -> -theta1,
    which sweeps the arm away from the obstacle: the same kind of motion, and
    no contact (a PD on (38) itself would drive the arm into the cylinder, and
    the stiff contact would time the contact solver, not the controller).
    """
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import LogVectorOutput

    from swerve import urdf
    from swerve.diagrams.scene import exact_cylinder_distances
    from swerve.systems.clearance import ClearanceMonitor
    from swerve.systems.reference import PAPER_TIMES, PAPER_WAYPOINTS, PiecewiseLinearPath

    path = PiecewiseLinearPath(PAPER_TIMES, [(-a, b) for a, b in PAPER_WAYPOINTS])

    class TrivialPd(LeafSystem):
        def __init__(self):
            super().__init__()
            self._state = self.DeclareVectorInputPort("estimated_state", 4)
            self.DeclareVectorOutputPort("actuation", 2, self._calc)  # time and state

        def _calc(self, context, output):
            q1, q2, v1, v2 = self._state.Eval(context)
            r1, r2, w1, w2 = path.terms(context.get_time())
            output.SetFromVector(
                [200.0 * (r1 - q1) + 30.0 * (w1 - v1), 200.0 * (r2 - q2) + 30.0 * (w2 - v2)]
            )

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    parser = Parser(plant)
    urdf.add_package(parser.package_map())
    (arm,) = parser.AddModelsFromUrl(urdf.ARM_URL)
    (obstacle,) = parser.AddModelsFromUrl(urdf.OBSTACLE_URL)
    body = plant.GetBodyByName("obstacle", obstacle)
    plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform([0.0, 0.7, 0.0]))
    plant.Finalize()
    # The same clearance query as the paper's diagram: the cylinder's distance
    # in closed form (a sphere of its radius in the arm's plane).
    exact_cylinder_distances(
        scene_graph, plant, [plant.get_body(i) for i in plant.GetBodyIndices(arm)], [body]
    )
    pd = builder.AddNamedSystem("pd", TrivialPd())
    builder.Connect(plant.get_state_output_port(arm), pd.get_input_port())
    builder.Connect(pd.get_output_port(), plant.get_actuation_input_port(arm))
    arm_geometries = [
        g
        for i in plant.GetBodyIndices(arm)
        for g in plant.GetCollisionGeometriesForBody(plant.get_body(i))
    ]
    clearance = builder.AddNamedSystem(
        "clearance", ClearanceMonitor(arm_geometries, plant.GetCollisionGeometriesForBody(body))
    )
    builder.Connect(scene_graph.get_query_output_port(), clearance.get_input_port())
    # As in the paper's diagram: no contact with the obstacle.
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(
            GeometrySet(arm_geometries), GeometrySet(plant.GetCollisionGeometriesForBody(body))
        )
    )
    for port in (
        plant.get_state_output_port(arm),
        pd.get_output_port(),
        clearance.get_output_port(),
    ):
        LogVectorOutput(port, builder)
    return builder.Build(), plant, arm


def _advance(diagram, plant, arm, duration, integrator, accuracy, max_step, positions=(0.0, 0.1)):
    from pydrake.systems.analysis import Simulator

    from swerve.diagrams.run import configure_integrator

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), arm, list(positions))
    integ = configure_integrator(simulator, integrator, accuracy, max_step)
    simulator.Initialize()
    t = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - t
    return wall, integ.get_num_steps_taken(), integ.get_num_derivative_evaluations()


def measure_advance(runs: int, duration: float = 6.0) -> dict:
    from swerve.diagrams import PAPER, make_swerve_diagram
    from swerve.diagrams.run import ACCURACY, INTEGRATOR, MAX_STEP

    cases = {"baseline": None}
    for variant in ("none", "feedforward", "full", "governed"):
        cases[variant] = (PAPER, variant)
    cases["full, digital 1 ms"] = (PAPER.replace(**{"control.period": 1e-3}), "full")
    cases["full, digital 5 ms"] = (PAPER.replace(**{"control.period": 5e-3}), "full")
    out = {}
    from benchmarks.scipy_peer import peer_run

    # One untimed run of each kind first: the first call of a compiled kernel
    # loads numba's machinery and cache (about 0.7 s, swerve.systems.jit),
    # which is the process's cost, not the run's.
    peer_run()
    for variant in ("full", "governed"):
        swerve = make_swerve_diagram(PAPER, variant=variant)
        _advance(swerve.diagram, swerve.plant, swerve.arm, 0.5, INTEGRATOR, ACCURACY, MAX_STEP)
    peers = [peer_run() for _ in range(runs)]
    out["SciPy peer (full)"] = {
        "advance_to_s": _spread([p["wall_s"] for p in peers]),
        "steps": peers[0]["steps"],
        "derivative_evaluations": peers[0]["derivative_evaluations"],
    }
    for name, case in cases.items():
        walls = []
        for _ in range(runs):
            if case is None:
                diagram, plant, arm = make_baseline()
            else:
                swerve = make_swerve_diagram(case[0], variant=case[1])
                diagram, plant, arm = swerve.diagram, swerve.plant, swerve.arm
            wall, steps, derivatives = _advance(
                diagram, plant, arm, duration, INTEGRATOR, ACCURACY, MAX_STEP
            )
            walls.append(wall)
        out[name] = {
            "advance_to_s": _spread(walls),
            "steps": steps,
            "derivative_evaluations": derivatives,
        }
    return out


def _time_per_call(fn, n: int) -> float:
    fn()  # warm up (allocations, first-call costs)
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


def measure_controller(n: int = 5000) -> dict:
    """Microseconds for one controller evaluation and for each block alone."""
    from swerve.diagrams import PAPER, make_swerve_diagram
    from swerve.diagrams.swerve_diagram import make_controller_plant
    from swerve.systems.control import LinearizingTorque, PdController
    from swerve.systems.reference import ReferenceGenerator
    from swerve.systems.time_scaling import FeedbackTimeScaling, FeedforwardTimeScaling
    from swerve.systems.transform import CoordinateTransform

    region = PAPER.regions[0]
    swerve = make_swerve_diagram(PAPER, variant="full", log_period=None)
    context = swerve.diagram.CreateDefaultContext()
    torque = swerve.blocks["linearizing_torque"]
    port, torque_context = torque.GetOutputPort("actuation"), torque.GetMyContextFromRoot(context)
    # Two continuous states (plant and reference clock) near the obstacle.
    states = [np.array([0.6, 0.45, 1.0, 0.5, 2.2]), np.array([0.6001, 0.45, 1.0, 0.5, 2.2001])]
    result = _chain_timings(context, states, port, torque_context, swerve.diagram, n)
    result["blocks_us"] = {}

    def block(system, inputs, output):
        ctx = system.CreateDefaultContext()
        ports = [
            (system.GetInputPort(name), [np.asarray(v, float) for v in values])
            for name, values in inputs.items()
        ]
        out = system.GetOutputPort(output)
        toggle = [0]

        def fix():
            toggle[0] ^= 1
            for p, values in ports:
                p.FixValue(ctx, values[toggle[0]])

        def run():
            fix()
            out.Eval(ctx)

        return _time_per_call(run, n) - _time_per_call(fix, n)

    x_state = ([2.0, 0.5, 1.2, 0.4], [2.0001, 0.5, 1.2, 0.4])
    blocks = result["blocks_us"]
    blocks["reference"] = block(ReferenceGenerator(region), {"tau": ([2.2], [2.2001])}, "reference")
    blocks["eta"] = block(
        FeedforwardTimeScaling(region, PAPER.control.vmax),
        {"reference": ([2.0, 0.5, -1.5, 0.3], [2.0001, 0.5, -1.5, 0.3])},
        "desired_state",
    )
    blocks["psi"] = block(
        CoordinateTransform(region),
        {"state": ([0.6, 0.45, 1.0, 0.5], [0.6001, 0.45, 1.0, 0.5])},
        "x_state",
    )
    blocks["feedback_time_scaling"] = block(
        FeedbackTimeScaling(region, PAPER.control.gamma), {"x_state": x_state}, "feedback_terms"
    )
    blocks["pd"] = block(
        PdController(wraps=(0,)),
        {"desired_state": x_state, "x_state": x_state, "s_feedback": ([2.0, 1.5], [2.0, 1.5])},
        "v",
    )
    blocks["linearizing_torque"] = block(
        LinearizingTorque(make_controller_plant()),
        {
            "estimated_state": ([0.6, 0.45, 1.0, 0.5], [0.6001, 0.45, 1.0, 0.5]),
            "v": ([1.0, 2.0],) * 2,
            "feedback_terms": ([0.1, 0.2, 2.0, 0.0, 0.0, 1.5],) * 2,
            "linearization": ([1.0, 0.2, 0.3, 1.5, 0.1, -0.2],) * 2,
        },
        "actuation",
    )
    return result


def measure_arm(path: str, n: int = 2000) -> dict:
    """One shipped n-joint scenario (its own variant): microseconds for one
    controller evaluation and one diagram time derivative, at two states of
    its own run next to the obstacle (where the squeeze is at work), and
    AdvanceTo over its duration: wall time, simulated/wall, steps. Skipped
    (with the reason) where the scenario's models are not installed."""
    from swerve.diagrams import make_swerve_diagram
    from swerve.diagrams.run import ACCURACY, INTEGRATOR, MAX_STEP, simulate
    from swerve.diagrams.scenario_file import load_scenario
    from swerve.systems.checks import ScenarioError

    try:
        scenario = load_scenario(path)
    except ScenarioError as err:
        return {"skipped": str(err)}
    run = simulate(scenario)
    swerve = make_swerve_diagram(scenario, log_period=None)
    wall, steps, derivatives = _advance(
        swerve.diagram,
        swerve.plant,
        swerve.arm,
        scenario.duration,
        INTEGRATOR,
        ACCURACY,
        MAX_STEP,
        positions=scenario.theta_initial(),
    )
    context = swerve.diagram.CreateDefaultContext()
    plant_context = swerve.plant.GetMyMutableContextFromRoot(context)
    clock = swerve.blocks["eta"].GetMyMutableContextFromRoot(context)
    nearest = int(np.argmin(run.traces["clearance"]))
    samples = [min(nearest + i, len(run.traces["t"]) - 1) for i in (0, 1)]
    states = []
    for i in samples:
        swerve.plant.SetPositions(plant_context, swerve.arm, run.traces["theta"][i])
        swerve.plant.SetVelocities(plant_context, swerve.arm, run.traces["theta_dot"][i])
        clock.get_mutable_continuous_state_vector().SetAtIndex(0, run.traces["tau"][i])
        states.append(context.get_continuous_state_vector().CopyToVector())
    torque = swerve.blocks["linearizing_torque"]
    port, torque_context = torque.GetOutputPort("actuation"), torque.GetMyContextFromRoot(context)
    timings = _chain_timings(context, states, port, torque_context, swerve.diagram, n)
    return {
        "variant": swerve.variant,
        "joints": scenario.num_joints,
        "duration_s": scenario.duration,
        "advance_to_s": wall,
        "simulated_over_wall": scenario.duration / wall,
        "steps": steps,
        "derivative_evaluations": derivatives,
    } | timings


def _chain_timings(context, states, port, port_context, diagram, n: int) -> dict:
    """Microseconds for the controller's torque and the diagram's time
    derivatives, alternating between two continuous states so that every
    cache is invalidated and every block recomputes."""
    flip = [0]

    def set_state():
        flip[0] ^= 1
        context.SetContinuousState(states[flip[0]])

    def chain():
        set_state()
        port.Eval(port_context)

    def derivatives():
        set_state()
        diagram.EvalTimeDerivatives(context)

    overhead = _time_per_call(set_state, n)
    return {
        "controller_eval_us": _time_per_call(chain, n) - overhead,
        "diagram_derivatives_us": _time_per_call(derivatives, n) - overhead,
    }


def compare(summary: dict, reference: dict) -> dict:
    """Each figure of TOLERANCES in ``summary`` against ``reference``."""
    rows = {}
    for key, tolerance in TOLERANCES.items():
        a = np.atleast_1d(summary[key]).astype(float)
        b = np.atleast_1d(reference[key]).astype(float)
        diff = float(np.max(np.abs(a - b)))
        rows[key] = {
            "fast": summary[key],
            "reference": reference[key],
            "difference": diff,
            "tolerance": tolerance,
            "within": diff <= tolerance,
        }
    return rows


def measure_accuracy() -> dict:
    """The fast configuration's summary, and the SciPy peer's, against a
    tight-tolerance reference."""
    from benchmarks.scipy_peer import peer_run
    from swerve.diagrams.run import simulate

    out, tight = {}, {}
    for variant in ("none", "feedforward", "full", "governed"):
        fast = simulate(variant=variant).summary.as_dict()
        tight[variant] = simulate(variant=variant, accuracy=1e-8, max_step=1e-3).summary.as_dict()
        out[variant] = {
            "figures": compare(fast, tight[variant]),
            "fast_wall_s": fast["sim_wall_s"],
            "reference_wall_s": tight[variant]["sim_wall_s"],
        }
    peer = peer_run()
    out["SciPy peer (full)"] = {
        "figures": compare(peer, tight["full"]),
        "fast_wall_s": peer["wall_s"],
        "reference_wall_s": tight["full"]["sim_wall_s"],
    }
    return out


def _fmt(value) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _print_report(r: dict) -> None:
    imp, build = r["import_s"], r["build_s"]
    print(f"Swerve benchmarks on {r['machine']}")
    print(f"integrator: {r['integrator']}")
    print(f"the controller's kernels: {r['kernels']} (swerve.systems.jit)\n")
    print(f"import swerve.diagrams: {imp['median']:.3f} s (median of {imp['runs']})")
    print(f"build the full diagram: {build['median'] * 1e3:.1f} ms (median of {build['runs']})\n")
    header = (
        "AdvanceTo, 6 s simulated",
        "median s",
        "min",
        "max",
        "steps",
        "derivs",
        "/baseline",
        "/peer",
    )
    print(f"{header[0]:<26}" + "".join(f"{h:>10}" for h in header[1:]))
    base = r["advance"]["baseline"]["advance_to_s"]["median"]
    peer = r["advance"]["SciPy peer (full)"]["advance_to_s"]["median"]
    for name, row in r["advance"].items():
        a = row["advance_to_s"]
        cells = (a["median"], a["min"], a["max"])
        print(
            f"{name:<26}"
            + "".join(f"{c:>10.3f}" for c in cells)
            + f"{row['steps']:>10}{row['derivative_evaluations']:>10}{a['median'] / base:>10.2f}"
            + f"{a['median'] / peer:>10.2f}"
        )
    c = r["controller"]
    print(f"\none controller evaluation (plant state -> torque): {c['controller_eval_us']:.1f} us")
    print(f"one diagram time-derivative evaluation: {c['diagram_derivatives_us']:.1f} us")
    print("each block alone: " + ", ".join(f"{k} {v:.1f} us" for k, v in c["blocks_us"].items()))
    print("\nn-joint arms (their own scenario and variant):")
    for name, arm in r["arms"].items():
        if "skipped" in arm:
            print(f"  {name}: skipped ({arm['skipped'][:120]})")
            continue
        print(
            f"  {name} ({arm['joints']} joints, {arm['variant']}): controller "
            f"{arm['controller_eval_us']:.1f} us, diagram derivatives "
            f"{arm['diagram_derivatives_us']:.1f} us; {arm['duration_s']:g} s simulated in "
            f"{arm['advance_to_s']:.3f} s ({arm['simulated_over_wall']:.2f} x real time, "
            f"{arm['steps']} steps, {arm['derivative_evaluations']} derivative evaluations)"
        )
    print("\ntargets:")
    for name, t in r["targets"].items():
        if t["measured"] is None:
            print(f"  {name}: not measured (its scenario was skipped)")
            continue
        verdict = "met" if t["met"] else "NOT met"
        print(f"  {name}: {t['measured']:.3f} against {t['target']}: {verdict}")
    print("\nfast configuration against the reference run (accuracy 1e-8, steps <= 1 ms):")
    for variant, row in r["accuracy"].items():
        fast, ref = row["fast_wall_s"], row["reference_wall_s"]
        print(f"  {variant} (fast {fast:.3f} s, reference {ref:.3f} s)")
        for key, f in row["figures"].items():
            within = "yes" if f["within"] else "NO"
            print(
                f"    {key:<18} fast {_fmt(f['fast']):<22} reference {_fmt(f['reference']):<22} "
                f"|diff| {f['difference']:.1e} <= {f['tolerance']:g}: {within}"
            )


def targets(result: dict) -> dict:
    """Each of TARGETS against this run's measurements (None where its
    scenario was skipped)."""
    adv = result["advance"]

    def median(name):
        return adv[name]["advance_to_s"]["median"]

    panda = result["arms"].get("Panda", {})
    measured = {
        "full_over_peer": median("full") / median("SciPy peer (full)"),
        "governed_over_peer": median("governed") / median("SciPy peer (full)"),
        "controller_eval_us": result["controller"]["controller_eval_us"],
        "digital_1ms_over_baseline": median("full, digital 1 ms") / median("baseline"),
        "panda_governed_controller_eval_us": panda.get("controller_eval_us"),
        "panda_simulated_over_wall": panda.get("simulated_over_wall"),
    }
    out = {}
    for name, (direction, bound) in TARGETS.items():
        value = measured[name]
        met = None if value is None else (value <= bound if direction == "<=" else value >= bound)
        out[name] = {"measured": value, "target": f"{direction} {bound:g}", "met": met}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--runs", type=int, default=5, help="runs per timing (default: 5, at least 1)"
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of tables"
    )
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    from swerve.diagrams.run import ACCURACY, INTEGRATOR, MAX_STEP
    from swerve.systems import jit

    kernels = f"compiled (numba {jit.numba.__version__})" if jit.COMPILED else "as written"
    result = {
        "machine": _machine(),
        "kernels": kernels,
        "integrator": f"{INTEGRATOR}, accuracy {ACCURACY:g}, max step {MAX_STEP:g} s, "
        "loggers at every step",
        "import_s": measure_import(),
        "build_s": measure_build(args.runs),
        "advance": measure_advance(args.runs),
        "controller": measure_controller(),
        "arms": {name: measure_arm(path) for name, path in ARMS.items()},
        "accuracy": measure_accuracy(),
    }
    result["targets"] = targets(result)
    if args.json:
        print(json.dumps(result))
    else:
        _print_report(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
