"""The ``diffik`` baseline: Drake's differential inverse kinematics beside Swerve.

What a Drake user reaches for first to move an arm along a path around
obstacles under joint-velocity limits: ``DifferentialInverseKinematicsSystem``
(pydrake.multibody.inverse_kinematics), which each control period T solves a
QP for the joint velocity v_next,

    min  G |S (Vd_TG - J_TG v_next)|^2 + |P (v_next - K (q_nominal - q))|^2
    s.t. phi_j + dphi_j/dq v_next T >= d_safe     (every obstacle within d_influence)
         |v_next_i| <= V_max (scaled down near a position limit)

with the goal frame G the arm's tip, its desired pose X_TG that of the tip at
theta_r(t) (Vd_TG = K_VX (X_TG_desired - X_TG) / T, translation only: the
axis mask S), the nominal posture theta_r(t) in J's null space (P), Drake's
collision constraint from a SceneGraphCollisionChecker of the same scene, and
its joint-velocity limit at V_max. Swerve writes only the glue: the tip's
desired pose (TipGoal), the integration of the commanded velocity into a
joint reference, q_cmd[k+1] = q_cmd[k] + T v_next[k] (VelocityIntegrator), and
the computed-torque tracking of (q_cmd, v_next) on the plant (the tracking
baseline's BaselineController). docs/baselines.md states the parameters.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import DifferentialInverseKinematicsSystem
from pydrake.multibody.math import SpatialVelocity
from pydrake.planning import DofMask, JointLimits, SceneGraphCollisionChecker
from pydrake.systems.framework import BusValue, LeafSystem, ValueProducer

from swerve.urdf import TIP_FRAME

PERIOD = 0.005
"""s: the differential IK's control period T (200 Hz, as a velocity-controlled
arm's servo loop)."""

POSTURE_GAIN = 1.0
"""1/s: K of the joint-centering cost, which pulls toward theta_r(t) in the
null space of the tip's Jacobian."""

CARTESIAN_WEIGHT = 100.0
"""G: the tip's cost weighed 100 x the posture's, as Drake's docs advise."""

TRANSLATION = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
"""The tip's axis mask [wx, wy, wz, vx, vy, vz]: its position is tracked, not
its orientation (a 2- or 3-joint arm cannot hold both)."""


def make_diffik(robot_diagram, arm, vmax: float, d_safe: float, d_influence: float):
    """Drake's DifferentialInverseKinematicsSystem for the arm of
    ``robot_diagram`` (a pydrake.planning.RobotDiagram of the same scene as
    the simulation), with the ingredients above."""
    plant = robot_diagram.plant()
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)  # its INFO line on allocating contexts
    try:
        checker = SceneGraphCollisionChecker(
            model=robot_diagram,
            robot_model_instances=[arm],
            edge_step_size=0.05,
            env_collision_padding=0.0,
            self_collision_padding=0.0,
        )
    finally:
        drake_log.setLevel(level)
    tip = plant.GetFrameByName(TIP_FRAME, arm).scoped_name().get_full()  # model::frame
    D = DifferentialInverseKinematicsSystem
    recipe = D.Recipe()
    cost = D.LeastSquaresCost.Config()
    cost.cartesian_qp_weight = CARTESIAN_WEIGHT
    cost.cartesian_axis_masks = {tip: TRANSLATION}
    recipe.AddIngredient(D.LeastSquaresCost(cost))
    centering = D.JointCenteringCost.Config()
    centering.posture_gain = POSTURE_GAIN
    centering.cartesian_axis_masks = {tip: TRANSLATION}
    recipe.AddIngredient(D.JointCenteringCost(centering))
    collision = D.CollisionConstraint.Config()
    collision.safety_distance = d_safe
    collision.influence_distance = d_influence
    recipe.AddIngredient(D.CollisionConstraint(collision))
    limits = JointLimits(plant)
    n = plant.num_velocities()
    rates = JointLimits(
        limits.position_lower(),
        limits.position_upper(),
        -vmax * np.ones(n),
        vmax * np.ones(n),
        limits.acceleration_lower(),
        limits.acceleration_upper(),
    )
    margins = D.JointVelocityLimitConstraint.Config()
    margins.min_margin, margins.influence_margin = 0.0, 0.1
    recipe.AddIngredient(D.JointVelocityLimitConstraint(margins, rates))
    unclamped = SpatialVelocity(np.full(3, 1e6), np.full(3, 1e6))  # the QP bounds v_next
    active = DofMask.MakeFromModel(plant, arm)  # the arm's joints, whatever else the model has
    return D(recipe, "world", checker, active, PERIOD, 1.0, unclamped), tip


@contextlib.contextmanager
def _quiet_stdout():
    """The QP's solver (OSQP, which DifferentialInverseKinematicsSystem picks
    and takes no options for) prints "Polishing not needed ..." to the C
    stdout on some solves; standard output is Swerve's (``--json``), so the
    file descriptor is pointed at /dev/null while it solves."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no standard output to mute
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class TipGoal(LeafSystem):
    """The desired pose of the tip: where it is with the arm at theta_r(t).

    .. pydrake_system::

        name: TipGoal
        input_ports:
        - theta_r
        output_ports:
        - desired_cartesian_poses

    - ``theta_r`` (n): the undeformed reference, rad.
    - ``desired_cartesian_poses``: a BusValue {tip frame: X_WT(theta_r)}, as
      DifferentialInverseKinematicsSystem takes it.

    ``plant`` is the planning model's plant (the same arm), ``tip`` the tip
    frame's scoped name in it.
    """

    def __init__(self, plant, tip: str):
        super().__init__()
        self._plant, self._tip = plant, tip
        model, frame = tip.split("::")
        self._frame = plant.GetFrameByName(frame, plant.GetModelInstanceByName(model))
        n = plant.num_positions()
        self._theta_r = self.DeclareVectorInputPort("theta_r", n)
        # The planning plant's context posed at theta_r: one per Context (a
        # cache entry, not member state), as in LinearizingTorque.
        self._context = self.DeclareCacheEntry(
            "planning plant context",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(plant.CreateDefaultContext()),
                calc=self._pose,
            ),
            prerequisites_of_calc={self._theta_r.ticket()},
        )
        self.DeclareAbstractOutputPort(
            "desired_cartesian_poses",
            lambda: AbstractValue.Make(BusValue()),
            self._calc_goal,
            prerequisites_of_calc={self._theta_r.ticket()},
        )

    def _pose(self, context, value):
        self._plant.SetPositions(value.get_mutable_value(), self._theta_r.Eval(context))

    def _calc_goal(self, context, output):
        plant_context = self._context.Eval(context)
        goal = BusValue()
        goal.Set(self._tip, Value[RigidTransform](self._frame.CalcPoseInWorld(plant_context)))
        output.set_value(goal)


class VelocityIntegrator(LeafSystem):
    """The joint reference of the commanded velocity, sampled every period T:
    v_cmd[k+1] = v_next(t_k), q_cmd[k+1] = q_cmd[k] + T v_cmd[k+1].

    .. pydrake_system::

        name: VelocityIntegrator
        input_ports:
        - commanded_velocity
        output_ports:
        - position
        - reference_state

    - ``commanded_velocity`` (n): DifferentialInverseKinematicsSystem's v_next, rad/s.
    - ``position`` (n): q_cmd, the position the differential IK starts from, rad.
    - ``reference_state`` (2n): (q_cmd, v_cmd), what computed torque tracks.

    The state starts at ``theta0`` at rest. ``durations``: the wall time of
    every differential-IK solve, s (a diagnostic, not state of the system).
    """

    def __init__(self, theta0, period: float = PERIOD):
        super().__init__()
        theta0 = np.asarray(theta0, dtype=float)
        n = len(theta0)
        self._period = float(period)
        self.durations: list[float] = []
        self._v = self.DeclareVectorInputPort("commanded_velocity", n)
        self._state = self.DeclareDiscreteState(np.concatenate([theta0, np.zeros(n)]))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "position",
            n,
            lambda context, out: out.SetFromVector(
                context.get_discrete_state(self._state).value()[:n]
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclareStateOutputPort("reference_state", self._state)

    def _update(self, context, state):
        x = context.get_discrete_state(self._state).value()
        n = len(x) // 2
        with _quiet_stdout():  # the QP is solved here, when v_next is evaluated
            start = time.perf_counter()
            v = np.asarray(self._v.Eval(context), dtype=float)
            self.durations.append(time.perf_counter() - start)
        state.get_mutable_vector(self._state).SetFromVector(
            np.concatenate([x[:n] + self._period * v, v])
        )
