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
        ("the CBF's second derivative of the distance, against differences", cbf_second_derivative),
    ):
        print(f"\n{title}:")
        for key, value in fn().items():
            print(f"  {key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
