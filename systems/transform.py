"""The coordinate transformation block psi of Figure 2."""

from __future__ import annotations

from pydrake.systems.framework import Diagram, LeafSystem

from swerve.systems.composition import Transform, as_transform
from swerve.systems.ellipsoid import EllipsoidRegion
from swerve.systems.split import build_split


class CoordinateTransform(Diagram):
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

    Built of CoordinateTransformTerms (Python), which computes every term in
    one evaluation, and a Demultiplexer (C++) that splits them into the two
    ports (swerve.systems.split).

    ``transform`` is psi (a swerve.systems.composition.Transform, any number
    of joints, its output map P an object; docs/reading.md, section 11) or,
    for the paper's psi, its one EllipsoidRegion.
    """

    def __init__(self, transform: Transform | EllipsoidRegion, num_positions: int | None = None):
        super().__init__()
        terms = CoordinateTransformTerms(transform, num_positions)
        n = terms.num_joints
        build_split(self, terms, [("x_state", 2 * n), ("linearization", n * n + n)])


class CoordinateTransformTerms(LeafSystem):
    """psi's terms at the plant state, on one wire: the math of
    CoordinateTransform (Transform.terms).

    .. pydrake_system::

        name: CoordinateTransformTerms
        input_ports:
        - state
        output_ports:
        - terms

    - ``state`` (2n): the plant state (theta, theta_dot) of the n joints.
    - ``terms`` (n (n + 3)): x, x_dot = J theta_dot, J row-major and h of (6).
    """

    def __init__(self, transform: Transform | EllipsoidRegion, num_positions: int | None = None):
        super().__init__()
        transform = as_transform(transform)
        n = transform.num_joints
        if num_positions is not None and num_positions != n:
            raise ValueError(f"psi is defined for {n} joints, got {num_positions} positions")
        self.num_joints = n
        self._terms = transform.terms
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort(
            "terms", n * (n + 3), self._calc, prerequisites_of_calc={self._state.ticket()}
        )

    def _calc(self, context, output):
        output.SetFromVector(self._terms(*self._state.Eval(context).tolist()))
