"""The PD law and the linearizing torque blocks of Figure 2."""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain

from swerve.systems.checks import ScenarioError, number_or_vector
from swerve.systems.n_joint_kernels import acceleration_kernel
from swerve.systems.region import wrap_angle

PAPER_KP = 200.0
PAPER_KD = 30.0


def pd_law(desired_state, x_state, s_feedback, kp, kd, wraps=()) -> list[float]:
    """v = Kp (x_ref - x) + Kd s (x_ref_rate - x_rate), the angles' errors wrapped.

    (37) read with the sign of (33) (docs/reading.md, section 6): the s_i turn the time
    derivatives into derivatives in the new time scales tau_i, so that in
    tau_i the error obeys e'' + Kd e' + Kp e = 0. ``desired_state`` and
    ``x_state`` are (value, rate) stacked; kp and kd one per coordinate.

    ``wraps`` names the coordinates whose error is wrapped into (-pi, pi]
    (none by default): psi's output map says which (Transform.wraps: the
    polar map's phi, the first; none for the identity, whose joint angles
    have their own ranges, docs/reading.md, section 11).
    """
    n = len(s_feedback)
    v = []
    for i in range(n):
        error = desired_state[i] - x_state[i]
        if i in wraps:
            error = wrap_angle(error)
        v.append(kp[i] * error + kd[i] * s_feedback[i] * (desired_state[n + i] - x_state[n + i]))
    return v


def check_gains(kp, kd, n: int | None = 2) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The PD gains, one per coordinate of n (any number when None); raises
    ScenarioError (naming control.kp or control.kd) unless each is finite and
    e'' + kd e' + kp e = 0 is stable."""
    gains = {}
    for key, value, other in (("control.kp", kp, "kd"), ("control.kd", kd, "kp")):
        pair = number_or_vector(key, value, n)
        if min(pair) <= 0:
            raise ScenarioError(
                key,
                value,
                f"must be > 0 (with control.{other} > 0) for a stable error equation "
                "e'' + kd e' + kp e = 0",
            )
        gains[key] = pair
    return gains["control.kp"], gains["control.kd"]


class PdController(LeafSystem):
    """The linear controller K of (33), as the PD law (37) (docs/reading.md, section 6).

    .. pydrake_system::

        name: PdController
        input_ports:
        - desired_state
        - x_state
        - s_feedback
        - desired_acceleration (acceleration_feedforward only)
        output_ports:
        - v

    - ``desired_state`` (2n): (x_ref, its rate) from the feedforward time
      scaling, rad and rad/s.
    - ``x_state`` (2n): x ((phi, nu) for the paper) and its rate, from psi.
    - ``s_feedback`` (n): (s1, s2) from the feedback time scaling.
    - ``desired_acceleration`` (n): with ``acceleration_feedforward`` (the
      governed variant), x_ref'' in the scaled time, added to v so that the
      error obeys e'' + Kd e' + Kp e = 0 (docs/governed.md).
    - ``v`` (n): the new input of (25)-(26).

    n is the number of joints, 2 by default; ``wraps`` names the coordinates
    whose error wraps into (-pi, pi], none by default (psi's output map says
    which: Transform.wraps, (0,) for the paper's polar phi), as pd_law's.
    """

    def __init__(
        self,
        kp=PAPER_KP,
        kd=PAPER_KD,
        *,
        acceleration_feedforward: bool = False,
        num_joints: int = 2,
        wraps: tuple[int, ...] = (),
    ):
        super().__init__()
        n = num_joints
        self._gains = check_gains(kp, kd, n)
        self._wraps = tuple(wraps) if isinstance(wraps, tuple | list) else None
        if self._wraps is None or not all(
            isinstance(i, int) and not isinstance(i, bool) and 0 <= i < n for i in self._wraps
        ):
            raise ValueError(f"wraps must be coordinate indices in [0, {n}), got {wraps!r}")
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._x_state = self.DeclareVectorInputPort("x_state", 2 * n)
        self._s = self.DeclareVectorInputPort("s_feedback", n)
        inputs = [self._desired, self._x_state, self._s]
        self._acceleration = None
        if acceleration_feedforward:
            self._acceleration = self.DeclareVectorInputPort("desired_acceleration", n)
            inputs.append(self._acceleration)
        self.DeclareVectorOutputPort(
            "v", n, self._calc_v, prerequisites_of_calc={p.ticket() for p in inputs}
        )

    def _calc_v(self, context, output):
        v = pd_law(
            self._desired.Eval(context).tolist(),
            self._x_state.Eval(context).tolist(),
            self._s.Eval(context).tolist(),
            *self._gains,
            self._wraps,
        )
        if self._acceleration is not None:
            a = self._acceleration.Eval(context)
            v = [vi + ai for vi, ai in zip(v, a, strict=True)]
        output.SetFromVector(v)


def linearized_acceleration(v, feedback_terms, linearization) -> np.ndarray:
    """u_theta = J^-1 (B^-1 (v - a) - h), from (5) and (25), in closed form.

    Args:
        v: the PD law's output (n).
        feedback_terms: (a1, a2, B11, B12, B21, B22): B in full (the
            rate-governed scale's B is not diagonal; the paper's is); for n
            joints, a (n) then B (n x n) row-major.
        linearization: (J11, J12, J21, J22, h1, h2); for n joints, J (n x n)
            row-major then h (n).
    """
    n = len(v)
    if n != 2:
        return _linearized_acceleration_n(v, feedback_terms, linearization)
    a1, a2, b11, b12, b21, b22 = feedback_terms
    J11, J12, J21, J22, h1, h2 = linearization
    e1, e2 = v[0] - a1, v[1] - a2
    # Diagonal B (the paper's (24)) is divided as before the wire carried a full
    # B: the general solve differs in the last bit, which moves the
    # error-controlled steps and the paper's figures in their fourth digit.
    if b12 == 0.0 and b21 == 0.0:
        u1, u2 = e1 / b11, e2 / b22
    else:
        det_b = b11 * b22 - b12 * b21
        if not math.isfinite(det_b) or det_b == 0.0:
            raise RuntimeError(f"the time scaling's B is singular (det B = {det_b})")
        u1, u2 = (b22 * e1 - b12 * e2) / det_b, (b11 * e2 - b21 * e1) / det_b
    u1 -= h1
    u2 -= h2
    det = J11 * J22 - J12 * J21
    if not math.isfinite(det) or det == 0.0:
        raise RuntimeError(f"the Jacobian of psi is singular (det J = {det})")
    return np.array([(J22 * u1 - J12 * u2) / det, (J11 * u2 - J21 * u1) / det])


def _linearized_acceleration_n(v, feedback_terms, linearization) -> np.ndarray:
    """linearized_acceleration for n joints, by two linear solves."""
    n = len(v)
    terms = np.asarray(feedback_terms, dtype=float)
    wire = np.asarray(linearization, dtype=float)
    a, B = terms[:n], terms[n:].reshape(n, n)
    J, h = wire[: n * n].reshape(n, n), wire[n * n :]
    det_b, det_j, u = acceleration_kernel(np.asarray(v, dtype=float), a, B, J, h)
    for name, det in (("the time scaling's B", det_b), ("the Jacobian of psi", det_j)):
        if not math.isfinite(det) or det == 0.0:
            raise RuntimeError(f"{name} is singular (det = {det})")
    return u


class LinearizedAcceleration(LeafSystem):
    """The joint acceleration the linearization asks for, u_theta =
    J^-1 (B^-1 (v - a) - h) of (5) and (25): the Python half of the
    linearizing torque (27) (linearized_acceleration).

    .. pydrake_system::

        name: LinearizedAcceleration
        input_ports:
        - v
        - feedback_terms
        - linearization
        output_ports:
        - desired_acceleration

    - ``v`` (n): from the PD law.
    - ``feedback_terms`` (n + n^2): (a, B row-major) from the feedback time
      scaling.
    - ``linearization`` (n^2 + n): (J row-major, h) from psi.
    - ``desired_acceleration`` (n): u_theta, rad/s^2.
    """

    def __init__(self, num_joints: int = 2):
        super().__init__()
        n = num_joints
        self._inputs = [
            self.DeclareVectorInputPort(name, size)
            for name, size in (
                ("v", n),
                ("feedback_terms", n + n * n),
                ("linearization", n * n + n),
            )
        ]
        self.DeclareVectorOutputPort(
            "desired_acceleration",
            n,
            self._calc,
            prerequisites_of_calc={p.ticket() for p in self._inputs},
        )

    def _calc(self, context, output):
        v, terms, linearization = (p.Eval(context).tolist() for p in self._inputs)
        output.SetFromVector(linearized_acceleration(v, terms, linearization))


class LinearizingTorque(Diagram):
    """The linearizing torque (27): tau = k + M J^-1 (-h + B^-1 (v - a)), one
    block of Figure 2 built from two: LinearizedAcceleration (u_theta, in
    Python) and Drake's InverseDynamics on the controller-side plant (in C++),
    tau = M(theta) u_theta + C(theta, theta_dot) theta_dot - tau_applied, with
    tau_applied the plant's force elements, joint damping and gravity, which
    is exactly k + M u_theta of (1)-(2).

    .. pydrake_system::

        name: LinearizingTorque
        input_ports:
        - estimated_state
        - v
        - feedback_terms
        - linearization
        output_ports:
        - actuation

    - ``estimated_state`` (2n): (theta, theta_dot) of the arm.
    - ``v`` (n): from the PD law.
    - ``feedback_terms`` (n + n^2): (a, B row-major) from the feedback time
      scaling.
    - ``linearization`` (n^2 + n): (J row-major, h) from psi.
    - ``actuation`` (n): the motor torques, N m, in the plant's actuator order.

    n is the controller plant's number of joints (each actuated).
    """

    def __init__(self, controller_plant: MultibodyPlant, model_context=None):
        """``model_context``: a context of ``controller_plant`` whose
        parameters (e.g. masses and inertias) the controller should use;
        the plant's defaults when None."""
        super().__init__()
        if not controller_plant.is_finalized():
            raise ValueError("the controller plant must be finalized")
        nq, nv = controller_plant.num_positions(), controller_plant.num_velocities()
        if nq != nv or nq < 1:
            raise ValueError(
                f"the linearizing torque needs an arm of revolute joints, got nq={nq}, nv={nv}"
            )
        B_act = controller_plant.MakeActuationMatrix()
        if B_act.shape != (nv, nv):
            raise ValueError(f"every joint must be actuated; actuation matrix is {B_act.shape}")
        # InverseDynamics keeps a pointer to the plant: it lives as long as this.
        self._controller_plant = controller_plant
        builder = DiagramBuilder()
        acceleration = builder.AddNamedSystem("acceleration", LinearizedAcceleration(nv))
        dynamics = builder.AddNamedSystem(
            "inverse_dynamics",
            InverseDynamics(
                controller_plant,
                InverseDynamics.InverseDynamicsMode.kInverseDynamics,
                model_context,
            ),
        )
        builder.Connect(
            acceleration.get_output_port(), dynamics.get_input_port_desired_acceleration()
        )
        builder.ExportInput(dynamics.get_input_port_estimated_state(), "estimated_state")
        for name in ("v", "feedback_terms", "linearization"):
            builder.ExportInput(acceleration.GetInputPort(name), name)
        torque = dynamics.get_output_port_generalized_force()
        if not np.array_equal(B_act, np.eye(nv)):
            # Actuation u with B u = tau.
            torque_to_actuation = builder.AddNamedSystem(
                "generalized_to_actuation", MatrixGain(np.linalg.inv(B_act))
            )
            builder.Connect(torque, torque_to_actuation.get_input_port())
            torque = torque_to_actuation.get_output_port()
        builder.ExportOutput(torque, "actuation")
        builder.BuildInto(self)
