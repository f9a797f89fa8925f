"""The coordinate transformation block psi of Figure 2."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from swerve.systems.composition import Transform, as_transform
from swerve.systems.ellipsoid import EllipsoidRegion


class CoordinateTransform(LeafSystem):
    """x = psi(theta) (14), its rate J theta_dot, J and h of (5)-(6).

    For the paper (one region), psi maps the joint angles to the modified
    polar coordinate (phi, nu) about theta0, squeezing the obstacle region S1
    to the point nu = 0 (docs/reading.md, section 3); outside S2 it is the polar map
    psi0 (10). For several regions psi = P o D (docs/reading.md, section 9): D squeezes
    each region's S1 into its theta0 on that region's S2 and is the identity
    elsewhere; P is the polar map about the first theta0 or the identity.
    J = d psi/d theta and h_i = theta_dot' H_i theta_dot (6), in closed form,
    are what the linearizing torque (27) needs.

    .. pydrake_system::

        name: CoordinateTransform
        input_ports:
        - state
        output_ports:
        - x_state
        - linearization

    - ``state`` (2n): the plant state (theta, theta_dot) of the n joints.
    - ``x_state`` (2n): x = psi(theta) ((phi, nu) for the paper) and its rate
      J theta_dot, rad and rad/s.
    - ``linearization`` (n^2 + n): J row-major (J11, J12, J21, J22 for two
      joints), then h of (6), rad/s^2: what the linearizing torque needs of
      psi, on one wire.

    ``transform`` is psi (a swerve.systems.composition.Transform, any number
    of joints, its output map P an object; docs/reading.md, section 11) or,
    for the paper's psi, its one EllipsoidRegion.
    """

    def __init__(self, transform: Transform | EllipsoidRegion, num_positions: int | None = None):
        super().__init__()
        transform = as_transform(transform)
        n = transform.num_joints
        if num_positions is not None and num_positions != n:
            raise ValueError(f"psi is defined for {n} joints, got {num_positions} positions")
        self._terms = transform.terms
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        size = n * (n + 3)
        self._psi = self.DeclareCacheEntry(
            "x, x_rate, J, h",
            ValueProducer(allocate=lambda: AbstractValue.Make((0.0,) * size), calc=self._calc_psi),
            prerequisites_of_calc={self._state.ticket()},
        )
        ticket = {self._psi.ticket()}
        for name, first, size in (("x_state", 0, 2 * n), ("linearization", 2 * n, n * n + n)):
            self.DeclareVectorOutputPort(
                name, size, self._make_calc(first, size), prerequisites_of_calc=ticket
            )

    def _calc_psi(self, context, value):
        value.set_value(self._terms(*self._state.Eval(context).tolist()))

    def _make_calc(self, first, size):
        def calc(context, output):
            output.SetFromVector(self._psi.Eval(context)[first : first + size])

        return calc
