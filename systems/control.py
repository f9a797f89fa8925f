"""The PD law and the linearizing torque blocks of Figure 2."""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain

from swerve.systems.checks import ScenarioError, number_or_pair
from swerve.systems.region import wrap_angle

PAPER_KP = 200.0
PAPER_KD = 30.0


def pd_law(desired_state, x_state, s_feedback, kp, kd) -> list[float]:
    """v = Kp (x_ref - x) + Kd s (x_ref_rate - x_rate), the phi error wrapped.

    (37) read with the sign of (33) (docs/reading.md, section 6): the s_i turn the time
    derivatives into derivatives in the new time scales tau_i, so that in
    tau_i the error obeys e'' + Kd e' + Kp e = 0. ``desired_state`` and
    ``x_state`` are (value, rate) stacked; kp and kd are pairs.
    """
    return [
        kp[0] * wrap_angle(desired_state[0] - x_state[0])
        + kd[0] * s_feedback[0] * (desired_state[2] - x_state[2]),
        kp[1] * (desired_state[1] - x_state[1])
        + kd[1] * s_feedback[1] * (desired_state[3] - x_state[3]),
    ]


def check_gains(kp, kd) -> tuple[tuple[float, float], tuple[float, float]]:
    """The PD gains as pairs; raises ScenarioError (naming control.kp or
    control.kd) unless each is finite and e'' + kd e' + kp e = 0 is stable."""
    gains = {}
    for key, value, other in (("control.kp", kp, "kd"), ("control.kd", kd, "kp")):
        pair = number_or_pair(key, value)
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

    - ``desired_state`` (4): (x_ref, its rate) from the feedforward time
      scaling, rad and rad/s.
    - ``x_state`` (4): (phi, nu) and its rate, from psi.
    - ``s_feedback`` (2): (s1, s2) from the feedback time scaling.
    - ``desired_acceleration`` (2): with ``acceleration_feedforward`` (the
      governed variant), x_ref'' in the scaled time, added to v so that the
      error obeys e'' + Kd e' + Kp e = 0 (docs/governed.md).
    - ``v`` (2): the new input of (25)-(26).
    """

    def __init__(self, kp=PAPER_KP, kd=PAPER_KD, *, acceleration_feedforward: bool = False):
        super().__init__()
        self._gains = check_gains(kp, kd)
        self._desired = self.DeclareVectorInputPort("desired_state", 4)
        self._x_state = self.DeclareVectorInputPort("x_state", 4)
        self._s = self.DeclareVectorInputPort("s_feedback", 2)
        inputs = [self._desired, self._x_state, self._s]
        self._acceleration = None
        if acceleration_feedforward:
            self._acceleration = self.DeclareVectorInputPort("desired_acceleration", 2)
            inputs.append(self._acceleration)
        self.DeclareVectorOutputPort(
            "v", 2, self._calc_v, prerequisites_of_calc={p.ticket() for p in inputs}
        )

    def _calc_v(self, context, output):
        v = pd_law(
            self._desired.Eval(context).tolist(),
            self._x_state.Eval(context).tolist(),
            self._s.Eval(context).tolist(),
            *self._gains,
        )
        if self._acceleration is not None:
            a = self._acceleration.Eval(context)
            v = [v[0] + a[0], v[1] + a[1]]
        output.SetFromVector(v)


def linearized_acceleration(v, feedback_terms, linearization) -> np.ndarray:
    """u_theta = J^-1 (B^-1 (v - a) - h), from (5) and (25), in closed form.

    Args:
        v: the PD law's output (2).
        feedback_terms: (a1, a2, B11, B12, B21, B22): B in full (the
            rate-governed scale's B is not diagonal; the paper's is).
        linearization: (J11, J12, J21, J22, h1, h2).
    """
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

    - ``v`` (2): from the PD law.
    - ``feedback_terms`` (6): (a, B row-major) from the feedback time scaling.
    - ``linearization`` (6): (J row-major, h) from psi.
    - ``desired_acceleration`` (2): u_theta, rad/s^2.
    """

    def __init__(self):
        super().__init__()
        self._inputs = [
            self.DeclareVectorInputPort(name, size)
            for name, size in (("v", 2), ("feedback_terms", 6), ("linearization", 6))
        ]
        self.DeclareVectorOutputPort(
            "desired_acceleration",
            2,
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
    - ``v`` (2): from the PD law.
    - ``feedback_terms`` (6): (a, B row-major) from the feedback time scaling.
    - ``linearization`` (6): (J row-major, h) from psi.
    - ``actuation`` (n): the motor torques, N m, in the plant's actuator order.
    """

    def __init__(self, controller_plant: MultibodyPlant, model_context=None):
        """``model_context``: a context of ``controller_plant`` whose
        parameters (e.g. masses and inertias) the controller should use;
        the plant's defaults when None."""
        super().__init__()
        if not controller_plant.is_finalized():
            raise ValueError("the controller plant must be finalized")
        nq, nv = controller_plant.num_positions(), controller_plant.num_velocities()
        if nq != 2 or nv != 2:
            raise ValueError(f"the linearizing torque needs a 2-joint arm, got nq={nq}, nv={nv}")
        B_act = controller_plant.MakeActuationMatrix()
        if B_act.shape != (nv, nv):
            raise ValueError(f"every joint must be actuated; actuation matrix is {B_act.shape}")
        # InverseDynamics keeps a pointer to the plant: it lives as long as this.
        self._controller_plant = controller_plant
        builder = DiagramBuilder()
        acceleration = builder.AddNamedSystem("acceleration", LinearizedAcceleration())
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
