"""The feedforward (eta) and feedback time-scale blocks of Figure 2.

Thin LeafSystem wrappers around swerve.systems.scaling. Each takes
``enabled``: with it off the block passes the identity time scale (s = 1;
s1 = s2 = 1, a = 0, B = I), which is how the diagram builds the paper's
"no time scaling" comparison without rewiring.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, LeafSystem, ValueProducer

from swerve.systems.composition import Transform, as_transform
from swerve.systems.ellipsoid import EllipsoidRegion
from swerve.systems.region import r_of_nu_kernel
from swerve.systems.scaling import (
    GOVERNOR_P,
    GOVERNOR_Q,
    feedback_kernel,
    feedforward_scale_flat,
    governed_wire_terms,
    reference_acceleration,
)
from swerve.systems.split import build_split


class FeedforwardTimeScaling(LeafSystem):
    """The feedforward time scaling eta of Section 3.1, (16)-(19).

    Holds the reference clock tau as its continuous state, tau(0) = 0, with
    dtau/dt = 1/s (16), where s = max(1, V / V_max) (19) and V is the largest
    joint rate, per unit tau, of the deformed reference
    theta_d = psi^-1(x_r) (18) (docs/reading.md, section 4). Outputs the scaled reference
    x_ref(t) = x_r(tau(t)) (17) and its time derivative (dx_r/dtau) / s.

    .. pydrake_system::

        name: FeedforwardTimeScaling
        input_ports:
        - reference
        - s_feedback (feedback_clock only)
        output_ports:
        - tau
        - desired_state
        - s
        - theta_d
        - desired_acceleration

    n is psi's number of joints (2 for the paper's psi).

    - ``reference`` (2n): x_r at tau and d x_r / d tau, from ReferenceGenerator
      (which reads ``tau``).
    - ``s_feedback`` (n): with ``feedback_clock``, the feedback time scales
      (s, ..., s) of the governed variant, which slow the clock as well.
    - ``tau`` (1): the reference clock, s. Depends on the state only.
    - ``desired_state`` (2n): (x_ref, d x_ref / dt), the reference of the
      closed loop, rad and rad/s.
    - ``s`` (1): the time-scale factor dt/dtau >= 1.
    - ``theta_d`` (n): psi^-1(x_ref), the obstacle-avoidance trajectory in
      joint space (Figures 7-8), rad.
    - ``desired_acceleration`` (n): the second derivative of x_ref per unit
      of the arm's time (t, or the governed variant's scaled time), rad/s^2
      (scaling.reference_acceleration): what the governed variant's PD
      feeds forward.

    ``transform`` is psi (a swerve.systems.composition.Transform: one squeeze
    per region and an output map) or, for the paper's psi, its one
    EllipsoidRegion. eta needs only psi^-1 and its rate, so it works for any
    psi (docs/reading.md, section 9).

    With ``enabled=False``, s = 1 and tau = t. With a ``period`` T, tau is a
    discrete state sampled like a digital controller's clock:
    tau[k+1] = tau[k] + T / s[k] (the forward-Euler form of (16)).

    With ``feedback_clock=True`` (the governed variant) an input port
    ``s_feedback`` (n) takes the common feedback time scale s_f, and the
    clock runs at dtau/dt = 1/(s s_f), the reference rate with it: the
    reference waits for the arm whenever the feedback scaling slows the arm,
    so that in the arm's scaled time the reference's derivatives stay those
    of eta (docs/governed.md).
    """

    def __init__(
        self,
        transform: Transform | EllipsoidRegion,
        vmax: float,
        *,
        enabled: bool = True,
        period: float | None = None,
        feedback_clock: bool = False,
    ):
        super().__init__()
        if not (vmax > 0 and math.isfinite(vmax)):
            raise ValueError(f"vmax must be a finite number > 0 (rad/s), got {vmax!r}")
        if period is not None and not (period > 0 and math.isfinite(period)):
            raise ValueError(f"period must be a finite number > 0 (s) or None, got {period!r}")
        self._transform = as_transform(transform)
        self._vmax = float(vmax)
        self._enabled = bool(enabled)
        self._period = period
        n = self._n = self._transform.num_joints
        self._reference = self.DeclareVectorInputPort("reference", 2 * n)
        self._feedback = self.DeclareVectorInputPort("s_feedback", n) if feedback_clock else None
        if period is None:
            self._tau_state = self.DeclareContinuousState(1)
        else:
            self._tau_state = self.DeclareDiscreteState(1)
            self.DeclarePeriodicDiscreteUpdateEvent(
                period_sec=period, offset_sec=0.0, update=self._advance_clock
            )
        # s once per reference: psi^-1 in n joints costs more than the cache.
        reference = {self._reference.ticket()}
        self._scale = self.DeclareCacheEntry(
            "feedforward time scale s",
            ValueProducer(allocate=lambda: AbstractValue.Make(1.0), calc=self._calc_scale),
            prerequisites_of_calc=reference,
        )
        scale = {self._scale.ticket(), self._reference.ticket()}
        if feedback_clock:
            scale.add(self._feedback.ticket())
        self.DeclareStateOutputPort("tau", self._tau_state)
        self.DeclareVectorOutputPort(
            "desired_state", 2 * n, self._calc_desired_state, prerequisites_of_calc=scale
        )
        self.DeclareVectorOutputPort(
            "s", 1, self._calc_s, prerequisites_of_calc={self._scale.ticket()}
        )
        self.DeclareVectorOutputPort(
            "theta_d", n, self._calc_theta_d, prerequisites_of_calc=reference
        )
        self.DeclareVectorOutputPort(
            "desired_acceleration", n, self._calc_acceleration, prerequisites_of_calc=reference
        )

    @property
    def enabled(self) -> bool:
        return self._enabled

    def _calc_scale(self, context, value):
        if not self._enabled:
            value.set_value(1.0)
            return
        reference = self._reference.Eval(context).tolist()
        value.set_value(feedforward_scale_flat(self._transform, *reference, self._vmax))

    def _clock_scale(self, context) -> float:
        """dt/dtau of the reference clock: s, times the feedback time scale
        when the clock follows it (the governed variant)."""
        s = self._scale.Eval(context)
        if self._feedback is not None:
            s *= self._feedback.Eval(context)[0]
        return s

    def DoCalcTimeDerivatives(self, context, derivatives):
        if self._period is None:
            derivatives.get_mutable_vector().SetAtIndex(0, 1.0 / self._clock_scale(context))

    def _advance_clock(self, context, discrete_state):
        tau = context.get_discrete_state(self._tau_state).GetAtIndex(0)
        discrete_state.get_mutable_vector(self._tau_state).SetAtIndex(
            0, tau + self._period / self._clock_scale(context)
        )

    def _calc_desired_state(self, context, output):
        reference = self._reference.Eval(context).tolist()
        s = self._clock_scale(context)
        n = self._n
        output.SetFromVector((*reference[:n], *[v / s for v in reference[n:]]))

    def _calc_s(self, context, output):
        output.SetAtIndex(0, self._scale.Eval(context))

    def _calc_acceleration(self, context, output):
        output.SetFromVector(
            reference_acceleration(
                self._transform,
                self._reference.Eval(context).tolist(),
                self._vmax,
                self._enabled,
                s=self._scale.Eval(context) if self._enabled else None,
            )
        )

    def _calc_theta_d(self, context, output):
        output.SetFromVector(self._transform.inverse(self._reference.Eval(context)[: self._n]))


class _FeedbackTerms(LeafSystem):
    """What both feedback time scalings' math shares: (s, a, B) computed in
    one evaluation onto one port, ``terms`` (n + n + n^2: s, a, then B
    row-major). Subclasses declare their input ports, then call
    _declare_outputs with them, and compute the n (n + 2)-tuple in
    _terms_of(context)."""

    def _declare_outputs(self, inputs, n: int = 2) -> None:
        self.num_joints = n
        self.DeclareVectorOutputPort(
            "terms",
            n * (n + 2),
            lambda context, output: output.SetFromVector(self._terms_of(context)),
            prerequisites_of_calc={port.ticket() for port in inputs},
        )

    def _terms_of(self, context) -> tuple:
        raise NotImplementedError


class _SplitTerms(Diagram):
    """A feedback time scaling as Figure 2 draws it: its math (a
    _FeedbackTerms, Python) and a Demultiplexer (C++) that splits the terms
    into ``s_feedback`` (n) and ``feedback_terms`` (n + n^2: a, then B
    row-major), for the PD law and the linearizing torque
    (swerve.systems.split)."""

    def _build(self, math: _FeedbackTerms) -> None:
        n = math.num_joints
        build_split(self, math, [("s_feedback", n), ("feedback_terms", n + n * n)])
        self._math = math


class FeedbackTimeScaling(_SplitTerms):
    """The feedback time scaling of Section 3.2, (20)-(32).

    From the transformed state (x, x_dot) = ((phi, nu), its rate), computes
    the time-scale factors s_i = dt/dtau_i of (28)-(32) and the terms a, B of
    (22) with which d^2 x_i/dtau_i^2 = a_i + (B x_ddot)_i. The dots lost in
    (23)-(24) are restored by the chain rule (docs/reading.md, section 5); for these s_i,
    B is diagonal.

    .. pydrake_system::

        name: FeedbackTimeScaling
        input_ports:
        - x_state
        output_ports:
        - s_feedback
        - feedback_terms

    - ``x_state`` (4): (phi, nu) and its time derivative, rad and rad/s.
    - ``s_feedback`` (2): (s1, s2), dimensionless, > 0.
    - ``feedback_terms`` (6): a of (23) (rad/s^2 in the new time scales),
      then B of (24) row-major (diagonal here): what the linearizing torque
      needs, on one wire.

    With ``enabled=False``: s1 = s2 = 1, a = 0, B = I (the `none` and
    `feedforward` variants); the ports are then 2n, n and n + n^2 for any
    ``num_joints``, and ``region`` is unused.

    Built of FeedbackTimeScalingTerms (the math, in Python) and a
    Demultiplexer that splits its terms into the two ports.
    """

    def __init__(
        self, region: EllipsoidRegion | None, gamma, *, enabled: bool = True, num_joints: int = 2
    ):
        super().__init__()
        self._build(FeedbackTimeScalingTerms(region, gamma, enabled=enabled, num_joints=num_joints))

    @property
    def enabled(self) -> bool:
        return self._math.enabled


class FeedbackTimeScalingTerms(_FeedbackTerms):
    """The math of FeedbackTimeScaling: (s1, s2, a, B) of (22)-(32) on one
    port.

    .. pydrake_system::

        name: FeedbackTimeScalingTerms
        input_ports:
        - x_state
        output_ports:
        - terms

    - ``x_state`` (2n): x and its rate, from psi.
    - ``terms`` (n + n + n^2): s, a, then B row-major.
    """

    def __init__(
        self, region: EllipsoidRegion | None, gamma, *, enabled: bool = True, num_joints: int = 2
    ):
        super().__init__()
        if enabled and (region is None or region.ellipse is None):
            raise ValueError(
                "the paper's feedback scales (28)-(32) are formulas of an ellipse (35) in two "
                f"joints, got the region {region!r}"
            )
        gamma = tuple(float(g) for g in gamma)
        if len(gamma) != 2 or not all(g >= 0 and math.isfinite(g) for g in gamma):
            raise ValueError(f"gamma must be two finite numbers >= 0, got {gamma!r}")
        self._region = region
        self._gamma = gamma
        if enabled:  # the compiled kernels, the region's parameters bound once
            self._radius = partial(r_of_nu_kernel, *region.planar[2:])
            self._kernel = partial(feedback_kernel, region.k, region.a2)
        self._enabled = bool(enabled)
        self._identity = identity_terms(num_joints)
        self._x_state = self.DeclareVectorInputPort("x_state", 2 * num_joints)
        self._declare_outputs([self._x_state], num_joints)

    @property
    def enabled(self) -> bool:
        return self._enabled

    def _terms_of(self, context) -> tuple:
        if not self._enabled:
            return self._identity
        phi, nu, phi_dot, nu_dot = self._x_state.Eval(context).tolist()
        radius = self._radius(phi, nu)
        s1, s2, a1, a2, b11, b22 = self._kernel(nu, radius, phi_dot, nu_dot, *self._gamma)
        return (s1, s2, a1, a2, b11, 0.0, 0.0, b22)


class RateGovernedTimeScaling(_SplitTerms):
    """The `governed` variant's feedback time scaling: one common time scale
    s1 = s2 = s that is a barrier on the joint rates (docs/governed.md):

        theta_dot = J^-1 x_dot,  sigma = ||theta_dot||_p / V_max,
        s = (1 - sigma^p)^(-q)   (p = 8, q = 1 by default)

    a state-dependent time-scale transformation in the sense of (20)-(22),
    s >= 1, with a and B from the chain rule for this s (the dots of
    (23)-(24) restored, as for the paper's scales):

        a = -s (g' J^-1 h) x_dot,   B = s^2 I + s x_dot (J^-T g)',
        g = ds/dtheta_dot.

    B is not diagonal. Under exact linearization |theta_dot_j| < V_max for
    every finite state, for any psi (it needs only J and h of psi), any
    reference, any V_max and any number of joints n.

    .. pydrake_system::

        name: RateGovernedTimeScaling
        input_ports:
        - x_state
        - linearization
        output_ports:
        - s_feedback
        - feedback_terms

    - ``x_state`` (2n): x and its rate, from psi.
    - ``linearization`` (n^2 + n): J row-major and h, from psi.
    - ``s_feedback`` (n): (s, ..., s), dimensionless, >= 1.
    - ``feedback_terms`` (n + n^2): a (n), then B (n x n) row-major.

    Built of RateGovernedTimeScalingTerms (the math, in Python) and a
    Demultiplexer that splits its terms into the two ports.
    """

    def __init__(
        self, vmax: float, p: int = GOVERNOR_P, q: float = GOVERNOR_Q, *, num_joints: int = 2
    ):
        super().__init__()
        self._build(RateGovernedTimeScalingTerms(vmax, p, q, num_joints=num_joints))


class RateGovernedTimeScalingTerms(_FeedbackTerms):
    """The math of RateGovernedTimeScaling: (s, ..., s, a, B) on one port.

    .. pydrake_system::

        name: RateGovernedTimeScalingTerms
        input_ports:
        - x_state
        - linearization
        output_ports:
        - terms

    - ``x_state`` (2n): x and its rate, from psi.
    - ``linearization`` (n^2 + n): J row-major and h, from psi.
    - ``terms`` (n + n + n^2): s, ..., s, then a, then B row-major.
    """

    def __init__(
        self, vmax: float, p: int = GOVERNOR_P, q: float = GOVERNOR_Q, *, num_joints: int = 2
    ):
        super().__init__()
        if not (vmax > 0 and math.isfinite(vmax)):
            raise ValueError(f"vmax must be a finite number > 0 (rad/s), got {vmax!r}")
        if not (isinstance(p, int) and p >= 2):
            raise ValueError(f"p must be an integer >= 2, got {p!r}")
        self._vmax, self._p, self._q = float(vmax), p, float(q)
        n = self._n = int(num_joints)
        self._x_state = self.DeclareVectorInputPort("x_state", 2 * n)
        self._linearization = self.DeclareVectorInputPort("linearization", n * n + n)
        self._declare_outputs([self._x_state, self._linearization], n)

    def _terms_of(self, context) -> tuple:
        x_dot = self._x_state.Eval(context)[self._n :]
        linearization = self._linearization.Eval(context)
        return governed_wire_terms(x_dot, linearization, self._vmax, self._p, self._q)


def identity_terms(n: int) -> tuple:
    """(s, a, B row-major) with no feedback time scaling, for n joints."""
    return (1.0,) * n + (0.0,) * n + tuple(np.eye(n).ravel().tolist())


IDENTITY = identity_terms(2)
"""(s1, s2, a1, a2, B11, B12, B21, B22) with no feedback time scaling."""
