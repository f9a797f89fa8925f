"""The baselines of ``swerve bench``: controllers to compare the paper's with,
each one LeafSystem in the place of Figure 2's controller chain, on the same
plant, clearance monitor, loggers and summary (docs/baselines.md cites each).

All three track the undeformed reference theta_r with computed torque,
tau = M(theta) a + k(theta, theta_dot), from the controller plant (as the
linearizing torque does), and the nominal acceleration of the paper's PD
gains,

    a_nom = Kp (theta_r - theta) + Kd (theta_r_dot - theta_dot)

(theta_r'' = 0 between waypoints). They differ in what they do about the
obstacle and V_max:

- ``tracking``: nothing; it shows what the reference itself does.
- ``potential_field``: Khatib's repulsive potential on the signed distance d
  from SceneGraph, U = eta/2 (1/d - 1/d0)^2 for d < d0, its gradient in
  joint space through the plant's translational Jacobian at the witness
  point, with Khatib's velocity limiting: the joint velocity the PD and the
  potential ask for, theta_dot_d = theta_r_dot + (Kp e + repulsion) / Kd,
  is scaled by nu = min(1, V_max / |theta_dot_d|_inf) and tracked,
  a = -Kd (theta_dot - nu theta_dot_d).
- ``cbf_qp``: a safety filter: min |a - a_nom|^2 + rho delta^2 subject to a
  second-order control barrier function on h = d - D_SAFE,
  h'' + (alpha1 + alpha2) h' + alpha1 alpha2 h >= -delta (h'' exact: the
  witness point's acceleration and the distance's curvature, see
  ``nearest``), and first-order
  ones on V_max^2 - theta_dot_j^2 >= 0, posed each evaluation and solved with
  Drake's MathematicalProgram and Clarabel (bundled with Drake; an
  interior-point solver, accurate to 1e-8 where OSQP's default 1e-3 would
  blur the slack) unless the nominal command meets every barrier, when it is
  the optimum;
  delta >= 0 relaxes an infeasible barrier, and the ``slack`` output reports it.

Parameters by one rule, not tuned per problem (docs/baselines.md): the PD
gains are the paper's; the CBF's barrier dynamics are the PD's own
(alpha1 + alpha2 = Kd, alpha1 alpha2 = Kp); the potential's influence
distance is D0 and its gain makes the repulsion at d = D0 / 2, for a unit
gradient, equal to the PD's acceleration for a 1 rad error.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces
from pydrake.solvers import ClarabelSolver, MathematicalProgram
from pydrake.systems.framework import LeafSystem, ValueProducer

from swerve.systems.clearance import closest_pair, core_feature, distance_curvature

D0 = 0.10
"""m: the potential field's influence distance."""

D_SAFE = 0.005
"""m: the clearance the CBF keeps."""

ZERO_ROW = 1e-12
"""A barrier's coefficients of the acceleration at most this large are zero."""

LOOSE = 1e6
"""A barrier asking no more than a >= -LOOSE along its unit row never binds."""

SLACK_WEIGHT = 1e6
"""rho: the weight of the CBF's relaxation, where the hard barriers are infeasible."""


def potential_gain(kp: float, d0: float = D0) -> float:
    """eta such that eta (1/d - 1/d0) / d^2 = kp (1 rad) at d = d0 / 2."""
    d = 0.5 * d0
    return kp * d * d / (1.0 / d - 1.0 / d0)


def barrier_rates(kp: float, kd: float) -> tuple[float, float]:
    """alpha1, alpha2 with alpha1 + alpha2 = kd and alpha1 alpha2 = kp (the
    roots of the PD's characteristic polynomial, real for kd^2 >= 4 kp; their
    common real part otherwise)."""
    disc = kd * kd - 4.0 * kp
    if disc < 0:
        return 0.5 * kd, 0.5 * kd
    root = math.sqrt(disc)
    return 0.5 * (kd - root), 0.5 * (kd + root)


def khatib_acceleration(theta_dot, a_nom, repulsion, kd, vmax) -> np.ndarray:
    """Khatib's velocity-limited command: theta_dot_d = theta_dot + (a_nom +
    repulsion) / kd (the velocity the PD and the potential ask for), nu =
    min(1, vmax / |theta_dot_d|_inf), a = -kd (theta_dot - nu theta_dot_d)."""
    desired = np.asarray(theta_dot) + (np.asarray(a_nom) + np.asarray(repulsion)) / kd
    peak = float(np.max(np.abs(desired)))
    nu = 1.0 if peak <= vmax else vmax / peak
    return -kd * (np.asarray(theta_dot) - nu * desired)


class BaselineController(LeafSystem):
    """One of the baselines (``method`` in BASELINES), plant state and
    reference in, motor torques out.

    .. pydrake_system::

        name: BaselineController
        input_ports:
        - estimated_state
        - reference_state
        - geometry_query
        output_ports:
        - actuation
        - slack

    - ``estimated_state`` (2n): (theta, theta_dot) of the arm's n joints.
    - ``reference_state`` (2n): theta_r and its rate, from ReferenceGenerator.
    - ``geometry_query``: SceneGraph's QueryObject (the signed distance).
    - ``actuation`` (n): the generalized forces, N m (n: the controller
      plant's joints).
    - ``slack`` (1): the CBF's relaxation delta (0 for the other methods).

    ``pairs``: (arm geometry, obstacle geometry) ids; ``arm_frames``: for each
    arm geometry, (controller-plant body frame, X_BG pose of the geometry in
    it), so the witness point's Jacobian comes from the controller plant;
    ``shapes``: each arm and obstacle geometry's proximity shape (the cores
    of clearance.core_feature).

    ``qp_counts``: for the CBF-QP, how many programs this system has posed
    ("solved"), how many of them the nominal command met, so that no solver
    was called ("nominal"), how many were infeasible with the hard barriers and
    were relaxed ("relaxed"), and how many relaxed programs Clarabel did not
    solve either ("failed": the command is then the nominal one, unfiltered),
    over every evaluation of every context, like an integrator's evaluation
    counts (a diagnostic, not state of the system).
    """

    def __init__(self, method, controller_plant, pairs, arm_frames, shapes, kp, kd, vmax):
        super().__init__()
        if method not in COMMANDS:
            raise ValueError(f"method must be one of {', '.join(COMMANDS)}, got {method!r}")
        self._method = method
        self._command_of = COMMANDS[method]
        self._plant = controller_plant
        self._pairs = list(pairs)
        self._frames = dict(arm_frames)
        self._shapes = dict(shapes)
        self._kp, self._kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        self._vmax = float(vmax)
        n = self._n = controller_plant.num_velocities()
        B = controller_plant.MakeActuationMatrix()
        self._to_actuation = None if np.array_equal(B, np.eye(n)) else np.linalg.inv(B)
        self._kd_min = float(np.min(self._kd))
        self._eta = potential_gain(float(np.min(self._kp)))
        self._alpha = barrier_rates(float(np.min(self._kp)), self._kd_min)
        self._solver = ClarabelSolver()
        self.qp_counts = {"solved": 0, "nominal": 0, "relaxed": 0, "failed": 0}
        self._state = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._reference = self.DeclareVectorInputPort("reference_state", 2 * n)
        self._query = self.DeclareAbstractInputPort(
            "geometry_query", AbstractValue.Make(QueryObject())
        )
        # The controller plant's context (and a force buffer) at the measured
        # state, in a cache entry as in LinearizingTorque: one per Context,
        # set once per state, shared by the command and the torque.
        self._plant_context = self.DeclareCacheEntry(
            "controller plant context",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    (controller_plant.CreateDefaultContext(), MultibodyForces(controller_plant))
                ),
                calc=self._calc_plant_context,
            ),
            prerequisites_of_calc={self._state.ticket()},
        )
        inputs = {p.ticket() for p in (self._state, self._reference, self._query)}
        self._command = self.DeclareCacheEntry(
            "acceleration and slack",
            ValueProducer(
                allocate=lambda: AbstractValue.Make((np.zeros(n), 0.0)), calc=self._calc_command
            ),
            prerequisites_of_calc=inputs,
        )
        ticket = {self._command.ticket()}
        self.DeclareVectorOutputPort(
            "actuation", n, self._calc_actuation, prerequisites_of_calc=ticket
        )
        self.DeclareVectorOutputPort("slack", 1, self._calc_slack, prerequisites_of_calc=ticket)

    def _calc_plant_context(self, context, value):
        plant_context, _ = value.get_mutable_value()
        self._plant.SetPositionsAndVelocities(plant_context, self._state.Eval(context))

    def nearest(self, query, plant_context, theta_dot=None):
        """(d, grad d (n), bias): the smallest signed distance of the pairs,
        its gradient in theta and, given theta_dot (the CBF's need; 0
        otherwise), the part of its second derivative that the joint
        accelerations do not give, d'' = grad d . theta_ddot + bias, at the
        controller plant's current state.

        The bias is the arm's core point's n . Jdot theta_dot
        (CalcBiasTranslationalAcceleration) plus the distance's curvature
        (clearance.distance_curvature: the normal turns, and the nearest
        point slides along a turning link), exact for the shapes Swerve
        builds (capsules and spheres on the arm; spheres, cylinders and boxes
        as obstacles) and the fixed-point term alone for others."""
        best = None
        for a, o in self._pairs:
            pair = closest_pair(query, a, o)
            if pair is not None and (best is None or pair.distance < best[0].distance):
                best = (pair, a, o)
        if best is None:
            return math.inf, np.zeros(self._n), 0.0
        pair, a, o = best
        n = np.asarray(pair.nhat_BA_W)
        if not np.all(np.isfinite(n)):
            # Touching shapes can give no normal (NaN): no direction to keep
            # away in, for this evaluation (Drake's constraints abort on NaN).
            return math.inf, np.zeros(self._n), 0.0
        arm_kind, P_A, u_A = core_feature(self._shapes[a], pair.p_ACa)
        frame, X_BG = self._frames[a]
        world = self._plant.world_frame()
        at = (plant_context, JacobianWrtVariable.kV, frame, X_BG @ P_A, world, world)
        J = self._plant.CalcJacobianTranslationalVelocity(*at)
        d, grad = float(pair.distance), n @ J
        if theta_dot is None:
            return d, grad, 0.0
        bias = float(n @ self._plant.CalcBiasTranslationalAcceleration(*at)[:, 0])
        obstacle_kind, c_O, _ = core_feature(self._shapes[o], pair.p_BCb)
        if arm_kind is None or obstacle_kind is None:
            return d, grad, bias
        X_WA = query.GetPoseInWorld(a)
        D = None
        if obstacle_kind == "point":
            D = float(np.linalg.norm(X_WA @ P_A - query.GetPoseInWorld(o) @ c_O))
        u = u_dot = None
        if arm_kind == "segment":
            u = X_WA.rotation() @ u_A
            omega = self._plant.EvalBodySpatialVelocityInWorld(plant_context, frame.body())
            u_dot = np.cross(omega.rotational(), u)
        return d, grad, bias + distance_curvature(n, J @ theta_dot, D, u, u_dot)

    def _calc_command(self, context, value):
        x = self._state.Eval(context)
        n = self._n
        theta, theta_dot = x[:n], x[n:]
        ref = self._reference.Eval(context)
        plant_context, _ = self._plant_context.Eval(context)
        a_nom = self._kp * (ref[:n] - theta) + self._kd * (ref[n:] - theta_dot)
        a, slack = self._command_of(self, context, plant_context, theta_dot, a_nom)
        value.set_value((np.asarray(a, dtype=float), float(slack)))

    def _track(self, context, plant_context, theta_dot, a_nom):
        """Computed-torque tracking: the nominal command, unfiltered."""
        return a_nom, 0.0

    def _repel(self, context, plant_context, theta_dot, a_nom):
        """Khatib's potential field and velocity limiting on the nominal command."""
        d, grad, _ = self.nearest(self._query.Eval(context), plant_context)
        repulsion = np.zeros(self._n)
        if 0.0 < d < D0:
            repulsion = self._eta * (1.0 / d - 1.0 / D0) / (d * d) * grad
        elif d <= 0.0:
            repulsion = self._eta * (1.0 / 1e-3 - 1.0 / D0) / 1e-6 * grad
        return khatib_acceleration(theta_dot, a_nom, repulsion, self._kd_min, self._vmax), 0.0

    def _safety_filter(self, context, plant_context, theta_dot, a_nom):
        """The CBF-QP safety filter on the nominal command."""
        return self._filter(self._query.Eval(context), plant_context, theta_dot, a_nom)

    def _filter(self, query, plant_context, theta_dot, a_nom):
        """The CBF-QP: hard barriers first; only where they are infeasible,
        the obstacle's barrier relaxed by delta >= 0 (weight SLACK_WEIGHT)."""
        if not (np.all(np.isfinite(theta_dot)) and np.all(np.isfinite(a_nom))):
            return a_nom, math.inf  # a failed run: the monitor stops it
        d, grad, bias = self.nearest(query, plant_context, theta_dot)
        self.qp_counts["solved"] += 1
        a, delta = self._solve(d, grad, bias, theta_dot, a_nom, relaxed=False)
        if a is None:
            self.qp_counts["relaxed"] += 1
            a, delta = self._solve(d, grad, bias, theta_dot, a_nom, relaxed=True)
        if a is None:
            self.qp_counts["failed"] += 1
            return a_nom, math.inf
        return a, delta

    def _solve(self, d, grad, bias, theta_dot, a_nom, relaxed: bool):
        a1, a2 = self._alpha
        barriers = []  # (coefficients of a, lower bound)
        distance = None
        if math.isfinite(d):
            # h = d - D_SAFE, h' = grad theta_dot, h'' = grad a + bias:
            # grad a (+ delta) >= -bias - (alpha1 + alpha2) h' - alpha1 alpha2 h.
            h, h_dot = d - D_SAFE, float(grad @ theta_dot)
            distance = (np.asarray(grad, dtype=float), -bias - (a1 + a2) * h_dot - a1 * a2 * h)
            if not relaxed:
                barriers.append(distance)
        n = self._n
        for j in range(n):
            # b = V_max^2 - theta_dot_j^2 >= 0: b' = -2 theta_dot_j a_j >= -alpha2 b.
            row = np.zeros(n)
            row[j] = -2.0 * theta_dot[j]
            barriers.append((row, -a2 * (self._vmax**2 - theta_dot[j] ** 2)))
        if not relaxed and all(row @ a_nom >= low for row, low in barriers):
            self.qp_counts["nominal"] += 1
            return np.asarray(a_nom, dtype=float), 0.0  # the nominal command is safe: the optimum
        prog = MathematicalProgram()
        a = prog.NewContinuousVariables(n, "a")
        prog.AddQuadraticErrorCost(np.eye(n), a_nom, a)
        for row, low in barriers:
            # A barrier the acceleration does not enter (a witness point on a
            # joint's axis, a joint at rest) holds or fails whatever a is;
            # given to Clarabel as a row of zeros, or of nearly zeros beside a
            # large bound, it stalls ("InsufficientProgress"). The others go
            # in as unit rows.
            norm = float(np.linalg.norm(row))
            if norm <= ZERO_ROW:
                if low > 0.0:
                    return None, 0.0
                continue
            if low / norm > -LOOSE:
                prog.AddLinearConstraint((row / norm)[None, :], [low / norm], [np.inf], a)
        if relaxed and distance is not None:
            delta = prog.NewContinuousVariables(1, "delta")
            prog.AddQuadraticCost(np.array([[2.0 * SLACK_WEIGHT]]), np.zeros(1), delta)
            prog.AddBoundingBoxConstraint(0.0, np.inf, delta)
            row, low = distance
            norm = max(float(np.linalg.norm(row)), 1.0)
            prog.AddLinearConstraint(
                np.hstack([row, [1.0]])[None, :] / norm,
                [low / norm],
                [np.inf],
                np.concatenate([a, delta]),
            )
        result = self._solver.Solve(prog)
        if not result.is_success():
            return None, 0.0
        slack = float(result.GetSolution(delta)[0]) if relaxed and distance is not None else 0.0
        return result.GetSolution(a), slack

    def _calc_actuation(self, context, output):
        a, _ = self._command.Eval(context)
        plant_context, forces = self._plant_context.Eval(context)
        self._plant.CalcForceElementsContribution(plant_context, forces)
        tau = self._plant.CalcInverseDynamics(plant_context, a, forces)
        # Actuation u with B u = tau (B: the plant's actuation matrix).
        output.SetFromVector(tau if self._to_actuation is None else self._to_actuation @ tau)

    def _calc_slack(self, context, output):
        output.SetAtIndex(0, self._command.Eval(context)[1])


COMMANDS = {
    "tracking": BaselineController._track,
    "potential_field": BaselineController._repel,
    "cbf_qp": BaselineController._safety_filter,
}
"""Each baseline method's command: the nominal tracking command, filtered or not."""
