"""The measurements behind docs/performance.md's "where the time goes" and
docs/baselines.md's clearance finding: ``python -m benchmarks.findings``, from
the repository root. Deterministic except the profile's shares.

- FCL's capsule-cylinder distance against the closed form, on the paper's arm
  and a bench cylinder (the diagram's proximity cylinder put back), and the
  sphere Swerve uses instead;
- how many controller evaluations a per-step logger of the controller's
  output adds, on a one-block diagram and on the ``full`` variant, and how
  many the digital 1 ms mode makes;
- the summary at accuracies 1e-4 to 5e-4 against the tight run;
- the share of pydrake's crossings in a profile of controller evaluations;
- the hot-path kernels' time per call, compiled and as written; what
  compiling costs a process (numba's import, a run in a fresh interpreter);
  the floor of one Python block's evaluation in the systems framework; the
  per-step loggers' share of a run;
- the CBF filter's second derivative of the distance, exact and as the point
  fixed on the link gives it (the model before), against second differences
  of SceneGraph's distance (docs/baselines.md).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys

import numpy as np

CYLINDER = ((-0.3434, 0.7138), 0.1126)
"""The cylinder of bench problem 3 (seed 0), where the potential field chattered."""


def _analytic(query, inspector, a, o, radius) -> float:
    """The in-plane closed form: the capsule's axis segment to the cylinder's
    axis, minus both radii."""
    X_WA, c = query.GetPoseInWorld(a), query.GetPoseInWorld(o).translation()
    shape = inspector.GetShape(a)
    p1 = X_WA @ np.array([0.0, 0.0, shape.length() / 2])
    p2 = X_WA @ np.array([0.0, 0.0, -shape.length() / 2])
    seg = (p2 - p1)[:2]
    u = np.clip(np.dot(c[:2] - p1[:2], seg) / np.dot(seg, seg), 0.0, 1.0)
    return float(np.linalg.norm(p1[:2] + u * seg - c[:2])) - shape.radius() - radius


def fcl_cylinder_errors(poses: int = 2000, seed: int = 0) -> dict:
    """|SceneGraph distance - closed form| over random poses, for the obstacle
    as a Cylinder (FCL's GJK) and as the Sphere Swerve gives it."""
    from pydrake.geometry import Cylinder

    from swerve.diagrams import PAPER, make_swerve_diagram
    from swerve.diagrams.scenario import Obstacle
    from swerve.systems.clearance import closest_pair

    center, radius = CYLINDER
    swerve = make_swerve_diagram(
        PAPER.replace(obstacles=[Obstacle(center=center, radius=radius)]), log_period=None
    )
    monitor = swerve.blocks["clearance"]
    inspector = swerve.scene_graph.model_inspector()
    thetas = np.random.default_rng(seed).uniform(-np.pi, np.pi, (poses, 2))
    out = {}
    for shape in ("sphere (Swerve)", "cylinder (FCL's GJK)"):
        context = swerve.diagram.CreateDefaultContext()
        sg_context = swerve.scene_graph.GetMyMutableContextFromRoot(context)
        if shape.startswith("cylinder"):
            for _, o in monitor._pairs:
                swerve.scene_graph.ChangeShape(
                    sg_context, swerve.plant.get_source_id(), o, Cylinder(radius, 1.0)
                )
        plant_context = swerve.plant.GetMyMutableContextFromRoot(context)
        errors = []
        for theta in thetas:
            swerve.plant.SetPositions(plant_context, swerve.arm, theta)
            query = swerve.scene_graph.get_query_output_port().Eval(sg_context)
            for a, o in monitor._pairs:
                pair = closest_pair(query, a, o)
                if pair is not None:
                    errors.append(abs(pair.distance - _analytic(query, inspector, a, o, radius)))
        errors = np.array(errors)
        out[shape] = {
            "pairs": len(errors),
            "max_error_m": float(errors.max()),
            "share_above_1um": float(np.mean(errors > 1e-6)),
            "share_above_0.1mm": float(np.mean(errors > 1e-4)),
        }
    return out


def logger_reevaluations() -> dict:
    """Controller calls against derivative evaluations, with and without a
    per-step logger of the controller's output: on a one-block diagram (the
    arm and one Python PD) and on the ``full`` variant."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import LogVectorOutput

    from swerve import urdf
    from swerve.diagrams import PAPER, make_swerve_diagram
    from swerve.diagrams.run import ACCURACY, INTEGRATOR, MAX_STEP, configure_integrator
    from swerve.systems import control

    calls = [0]

    class Pd(LeafSystem):
        def __init__(self):
            super().__init__()
            self.x = self.DeclareVectorInputPort("x", 4)
            self.DeclareVectorOutputPort(
                "u", 2, self._calc, prerequisites_of_calc={self.x.ticket()}
            )

        def _calc(self, context, output):
            calls[0] += 1
            q1, q2, v1, v2 = self.x.Eval(context)
            output.SetFromVector([-20 * q1 - 5 * v1, -20 * (q2 - 1) - 5 * v2])

    out = {}
    for logged in (False, True):
        calls[0] = 0
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
        parser = Parser(plant)
        urdf.add_package(parser.package_map())
        (arm,) = parser.AddModelsFromUrl(urdf.ARM_URL)
        plant.Finalize()
        pd = builder.AddSystem(Pd())
        builder.Connect(plant.get_state_output_port(arm), pd.get_input_port())
        builder.Connect(pd.get_output_port(), plant.get_actuation_input_port(arm))
        LogVectorOutput(plant.get_state_output_port(arm), builder)
        if logged:
            LogVectorOutput(pd.get_output_port(), builder)
        simulator = Simulator(builder.Build())
        integrator = configure_integrator(simulator, INTEGRATOR, ACCURACY, MAX_STEP)
        simulator.AdvanceTo(3.0)
        out[f"one block, torque logged: {logged}"] = {
            "derivative_evaluations": integrator.get_num_derivative_evaluations(),
            "controller_calls": calls[0],
        }

    original = control.LinearizedAcceleration._calc

    def counted(self, context, output):
        calls[0] += 1
        original(self, context, output)

    control.LinearizedAcceleration._calc = counted
    try:
        cases = {
            "full, loggers: False": (PAPER, None),
            "full, loggers: True": (PAPER, 0.0),
            "full, digital 1 ms, loggers: True": (PAPER.replace(**{"control.period": 1e-3}), 0.0),
        }
        for name, (scenario, log_period) in cases.items():
            calls[0] = 0
            swerve = make_swerve_diagram(scenario, variant="full", log_period=log_period)
            simulator = Simulator(swerve.diagram)
            context = simulator.get_mutable_context()
            swerve.plant.SetPositions(
                swerve.plant.GetMyMutableContextFromRoot(context), swerve.arm, [0.0, 0.1]
            )
            integrator = configure_integrator(simulator, INTEGRATOR, ACCURACY, MAX_STEP)
            simulator.AdvanceTo(6.0)
            out[name] = {
                "derivative_evaluations": integrator.get_num_derivative_evaluations(),
                "controller_calls": calls[0],
            }
    finally:
        control.LinearizedAcceleration._calc = original
    return out


def accuracy_sweep(accuracies=(1e-4, 2e-4, 3e-4, 5e-4)) -> dict:
    """Each figure's difference from the tight run (benchmarks.TOLERANCES),
    per accuracy and variant, with the derivative evaluations and steps."""
    from benchmarks.__main__ import compare
    from swerve.diagrams.run import simulate

    out = {}
    for variant in ("none", "full", "governed"):
        tight = simulate(variant=variant, accuracy=1e-8, max_step=1e-3).summary
        for accuracy in accuracies:
            s = simulate(variant=variant, accuracy=accuracy).summary
            rows = compare(s.as_dict(), tight.as_dict())
            out[f"{variant} at {accuracy:g}"] = {
                "derivative_evaluations": s.derivative_evaluations,
                "steps": s.steps,
                "worst_share_of_tolerance": max(
                    r["difference"] / r["tolerance"] for r in rows.values()
                ),
                "worst_figure": max(
                    rows, key=lambda k: rows[k]["difference"] / rows[k]["tolerance"]
                ),
            }
    return out


def profile_shares(evaluations: int = 20000) -> dict:
    """Under cProfile, the shares of the controller evaluations' time spent in
    pydrake's Eval / SetFromVector and in Swerve's math modules."""
    from swerve.diagrams import PAPER, make_swerve_diagram

    swerve = make_swerve_diagram(PAPER, variant="full", log_period=None)
    context = swerve.diagram.CreateDefaultContext()
    torque = swerve.blocks["linearizing_torque"]
    port, torque_context = torque.GetOutputPort("actuation"), torque.GetMyContextFromRoot(context)
    states = [np.array([0.6, 0.45, 1.0, 0.5, 2.2]), np.array([0.6001, 0.45, 1.0, 0.5, 2.2001])]

    def run(n):
        for i in range(n):
            context.SetContinuousState(states[i & 1])
            port.Eval(torque_context)

    run(100)
    profile = cProfile.Profile()
    profile.runcall(run, evaluations)
    stats = pstats.Stats(profile).stats
    total = sum(v[2] for v in stats.values())  # tottime
    crossings = sum(
        v[2]
        for k, v in stats.items()
        if k[2]
        in (
            "<built-in method pydrake.systems.framework.Eval>",
            "<built-in method pydrake.systems.framework.SetFromVector>",
        )
    )
    # The plain math functions: the math modules, and those that live beside
    # their LeafSystem (the PD law, u_theta, the reference path).
    math_files = ("region.py", "scaling.py", "composition.py")
    math_functions = ("pd_law", "linearized_acceleration", "terms", "reference_terms")
    math = sum(
        v[2]
        for k, v in stats.items()
        if k[0].endswith(math_files)
        or (k[0].endswith(("control.py", "reference.py")) and k[2] in math_functions)
    )
    return {
        "evaluations": evaluations,
        "us_per_evaluation_profiled": 1e6 * total / evaluations,
        "share_eval_setfromvector": crossings / total,
        "share_math_functions": math / total,
    }


def crossing_counts(evaluations: int = 1000) -> dict:
    """Per time-derivative evaluation of the paper's diagram, `full` and
    `governed`, the crossings between Drake's C++ and Swerve's Python,
    counted under cProfile (deterministic in counts): the Python functions
    that C++ calls (the blocks' outputs, cache entries and derivatives),
    the input evaluations from Python, and the writes of an output."""
    from swerve.diagrams import PAPER, make_swerve_diagram

    writes = ("SetFromVector", "SetAtIndex", "set_value")
    out = {}
    for variant in ("full", "governed"):
        swerve = make_swerve_diagram(PAPER, variant=variant, log_period=None)
        context = swerve.diagram.CreateDefaultContext()
        states = [np.array([0.6, 0.45, 1.0, 0.5, 2.2]), np.array([0.6001, 0.45, 1.0, 0.5, 2.2001])]

        def run(n, swerve=swerve, context=context, states=states):
            for i in range(n):
                context.SetContinuousState(states[i & 1])
                swerve.diagram.EvalTimeDerivatives(context)

        run(100)
        profile = cProfile.Profile()
        profile.runcall(run, evaluations)
        stats = pstats.Stats(profile).stats
        # (file, line, name): (primitive calls, calls, tottime, cumtime, callers)
        from_cpp = sum(
            v[1]
            for k, v in stats.items()
            if k[0] != "~" and v[4] and all(caller[0] == "~" for caller in v[4])
        )
        evals = sum(v[1] for k, v in stats.items() if k[2].endswith("framework.Eval>"))
        written = sum(
            v[1] for k, v in stats.items() if k[0] == "~" and k[2].rstrip(">").endswith(writes)
        )
        out[variant] = {
            "python_calls_from_cpp": from_cpp / evaluations,
            "input_evaluations": evals / evaluations,
            "output_writes": written / evaluations,
        }
    return out


def cbf_second_derivative(states: int = 300, seed: int = 1) -> dict:
    """d'' along theta + theta_dot t at random states within 0.3 m of the
    paper's cylinder: the CBF filter's (BaselineController.nearest's bias) and
    the fixed surface witness point's n . Jdot theta_dot, each against a
    second difference of SceneGraph's distance (h = 1e-4 s)."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from swerve.diagrams.scenario import PAPER
    from swerve.diagrams.swerve_diagram import ClearanceScratch, make_swerve_diagram
    from swerve.systems.clearance import closest_pair

    swerve = make_swerve_diagram(PAPER, variant="cbf_qp")
    plant, controller = swerve.plant, swerve.blocks["controller"]
    context = swerve.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    controller_context = controller.GetMyContextFromRoot(context)
    query_port = controller.GetInputPort("geometry_query")
    scratch = ClearanceScratch(swerve)
    world = plant.world_frame()
    rng = np.random.default_rng(seed)
    exact, fixed, sizes, h = [], [], [], 1e-4
    for _ in range(states):
        theta, theta_dot = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)
        d0 = scratch(theta)
        if not 0.002 < d0 < 0.3:
            continue
        plant.SetPositionsAndVelocities(plant_context, swerve.arm, np.r_[theta, theta_dot])
        query = query_port.Eval(controller_context)
        second = (scratch(theta + h * theta_dot) - 2.0 * d0 + scratch(theta - h * theta_dot)) / h**2
        model_context, _ = controller._plant_context.Eval(controller_context)
        _, _, bias = controller.nearest(query, model_context, theta_dot)
        pair, a = min(
            ((closest_pair(query, a, o), a) for a, o in controller._pairs),
            key=lambda pair_a: pair_a[0].distance,
        )
        inspector = query.inspector()
        frame = plant.GetBodyFromFrameId(inspector.GetFrameId(a)).body_frame()
        p_BC = inspector.GetPoseInFrame(a) @ pair.p_ACa
        b = plant.CalcBiasTranslationalAcceleration(
            plant_context, JacobianWrtVariable.kV, frame, p_BC, world, world
        )
        exact.append(bias - second)
        fixed.append(float(np.asarray(pair.nhat_BA_W) @ b[:, 0]) - second)
        sizes.append(abs(second))
    exact, fixed = np.abs(exact), np.array(fixed)
    return {
        "states": len(sizes),
        "median |d''| (m/s^2)": float(np.median(sizes)),
        "exact: median, largest error (m/s^2)": (float(np.median(exact)), float(exact.max())),
        "fixed point: median, largest error (m/s^2)": (
            float(np.median(np.abs(fixed))),
            float(np.abs(fixed).max()),
        ),
        "fixed point: share too high (unsafe)": float(np.mean(fixed > 1e-6)),
    }


def _per_call_us(fn, n: int = 5000, repeat: int = 5) -> float:
    """The best of ``repeat`` means of ``n`` calls, in microseconds."""
    import timeit

    fn()
    return min(timeit.repeat(fn, number=n, repeat=repeat)) / n * 1e6


def kernel_speedups() -> dict:
    """Microseconds per call of each hot-path kernel, compiled and as
    written, at a state near the obstacle: the paper's psi, psi^-1, feedback
    scales and governed scale, and the Panda-sized squeeze (a rank-2 region
    in 7 joints) both ways. As written is measured in a fresh interpreter
    with SWERVE_JIT=0 (a compiled kernel's ``.py_func`` would still call the
    compiled kernels inside it)."""
    import json
    import os
    import subprocess

    from swerve.systems import jit

    if not jit.COMPILED:
        return {"skipped": "the kernels are not compiled (numba missing or SWERVE_JIT=0)"}
    code = (
        "import json; from benchmarks.findings import kernel_times; "
        "print(json.dumps(kernel_times()))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env=os.environ | {"SWERVE_JIT": "0"},
    )
    written = json.loads(done.stdout)
    return {
        name: f"{us:.2f} us compiled, {written[name]:.2f} us as written"
        for name, us in kernel_times().items()
    }


def kernel_times() -> dict:
    """Microseconds per call of each case of kernel_speedups, in this
    interpreter's mode (compiled or as written)."""
    from swerve.diagrams import PAPER
    from swerve.systems import region, scaling
    from swerve.systems.composition import Transform
    from swerve.systems.ellipsoid import EllipsoidRegion
    from swerve.systems.n_joint_kernels import squeezes_flat, unsqueezes_flat

    p = PAPER.regions[0].planar
    rng = np.random.default_rng(0)
    L = rng.normal(size=(2, 7))
    seven = EllipsoidRegion(theta0=tuple(rng.normal(size=7)), L=tuple(map(tuple, L)), k=2.0)
    shapes = Transform([seven])._shapes()
    # rho = 1.57: in S2, outside S1, where the squeeze is at work.
    theta = seven._theta0 + 1.4 * np.linalg.pinv(L) @ np.array([1.0, 0.5])
    rate = rng.normal(size=7)
    cases = {
        "psi (paper)": (region.psi_kernel, (*p, 0.6, 0.45, 1.0, 0.5)),
        "psi^-1 and rate (paper)": (region.inverse_kernel, (*p, 2.0, 0.5, -1.5, 0.3)),
        "feedback scales (paper)": (
            lambda *a: scaling.feedback_kernel(
                p[5], p[6], a[1], region.r_of_nu_kernel(*p[2:], *a[:2]), *a[2:]
            ),
            (2.0, 0.5, 1.2, 0.4, 0.3, 0.5),
        ),
        "governed scale (2 joints)": (
            scaling.governed_kernel,
            (1.2, 0.4, 1.0, 0.2, 0.3, 1.5, 0.1, -0.2, 1.5, 8, 1.0),
        ),
        "psi's squeeze (7 joints)": (squeezes_flat, (*shapes, theta, rate)),
        "psi^-1 and rate (7 joints)": (unsqueezes_flat, (*shapes, theta, rate)),
    }
    return {name: _per_call_us(lambda k=k, a=a: k(*a), n=2000) for name, (k, a) in cases.items()}


def compile_costs() -> dict:
    """What compiling costs a process: seconds to import numba, and to run
    the paper's experiment (`full`, 6 s) in a fresh interpreter, compiled
    (numba's on-disk cache warm) and as written (SWERVE_JIT=0)."""
    import os
    import subprocess

    code = (
        "import time; t = time.perf_counter(); from swerve.diagrams.run import simulate; "
        "simulate(variant='full'); print(time.perf_counter() - t)"
    )

    def run(env_jit: str, program: str = code) -> float:
        env = os.environ | {"SWERVE_JIT": env_jit}
        done = subprocess.run(
            [sys.executable, "-c", program], capture_output=True, text=True, env=env, check=True
        )
        return float(done.stdout.split()[-1])

    from swerve.systems import jit

    if not jit.COMPILED:
        return {"skipped": "numba is not installed or SWERVE_JIT=0 (pip install 'swerve[fast]')"}
    run("1")  # the cache warm
    numba_import = (
        "import time; t = time.perf_counter(); import numba; print(time.perf_counter() - t)"
    )
    return {
        "import numba (s)": round(min(run("1", numba_import) for _ in range(3)), 3),
        "import and one full run, compiled (s)": round(min(run("1") for _ in range(3)), 3),
        "import and one full run, as written (s)": round(min(run("0") for _ in range(3)), 3),
    }


def crossing_costs() -> dict:
    """The floor of a Python block in Drake's systems framework: microseconds
    to evaluate a vector output port of a LeafSystem whose calc does nothing,
    evaluates one vector input, or also writes a 4-vector, the input fed by a
    C++ PassThrough whose value is invalidated before each evaluation."""
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import PassThrough

    def block(calc_of):
        class Block(LeafSystem):
            def __init__(self):
                super().__init__()
                self.u = self.DeclareVectorInputPort("u", 4)
                self.DeclareVectorOutputPort(
                    "y", 4, calc_of(self), prerequisites_of_calc={self.u.ticket()}
                )

        builder = DiagramBuilder()
        source = builder.AddSystem(PassThrough(4))
        system = builder.AddSystem(Block())
        builder.Connect(source.get_output_port(), system.get_input_port())
        builder.ExportInput(source.get_input_port())
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        fixed = diagram.get_input_port().FixValue(context, np.ones(4))
        port, system_context = system.get_output_port(), system.GetMyContextFromRoot(context)

        def run():
            fixed.GetMutableData()  # invalidates the input and everything downstream
            port.Eval(system_context)

        return _per_call_us(run) - _per_call_us(fixed.GetMutableData)

    return {
        "calc doing nothing (us)": round(block(lambda s: lambda c, o: None), 2),
        "calc evaluating its input (us)": round(block(lambda s: lambda c, o: s.u.Eval(c)), 2),
        "calc evaluating its input and writing its output (us)": round(
            block(lambda s: lambda c, o: o.SetFromVector(s.u.Eval(c).tolist())), 2
        ),
    }


def logger_cost(runs: int = 3) -> dict:
    """AdvanceTo of `full` over 6 s with the loggers at every step and with
    none (log_period None): the share of the run the loggers' evaluations take."""
    from benchmarks.__main__ import _advance
    from swerve.diagrams import PAPER, make_swerve_diagram
    from swerve.diagrams.run import ACCURACY, INTEGRATOR, MAX_STEP

    walls = {}
    for label, period in (("loggers at every step", 0.0), ("no loggers", None)):
        times = []
        for _ in range(runs):
            swerve = make_swerve_diagram(PAPER, variant="full", log_period=period)
            args = (swerve.diagram, swerve.plant, swerve.arm, 6.0, INTEGRATOR, ACCURACY, MAX_STEP)
            times.append(_advance(*args)[0])
        walls[label] = min(times)
    share = 1.0 - walls["no loggers"] / walls["loggers at every step"]
    return {k: f"{v:.3f} s" for k, v in walls.items()} | {"the loggers' share": f"{share:.0%}"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.findings", description=__doc__.splitlines()[0]
    )
    parser.parse_args(argv)
    for title, fn in (
        ("FCL's capsule-cylinder distance against the closed form", fcl_cylinder_errors),
        ("controller calls with and without a per-step torque logger", logger_reevaluations),
        ("the summary at coarser accuracies, against the tight run", accuracy_sweep),
        ("a profile of controller evaluations", profile_shares),
        ("the hot-path kernels, compiled and as written", kernel_speedups),
        ("what compiling costs a process", compile_costs),
        ("the floor of a Python block's output", crossing_costs),
        ("the crossings of one derivative evaluation", crossing_counts),
        ("the per-step loggers' share of a run", logger_cost),
        ("the CBF's second derivative of the distance, against differences", cbf_second_derivative),
    ):
        print(f"\n{title}:")
        for key, value in fn().items():
            print(f"  {key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
