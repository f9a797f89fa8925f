"""The reference generator: theta_r(tau) from waypoints, in polar form.

Implements the "reference" block of the paper's Figure 2 and the experiment's
reference (38) (docs/reading.md, section 7), which is piecewise linear in time.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from swerve.systems.composition import Transform, as_transform
from swerve.systems.ellipsoid import EllipsoidRegion

# The paper's reference (38): (0, 0.1) -> (0, 0.4) over 1 s, then
# (0, 0.4) -> (3.14, 0.4) over 3 s, then held.
PAPER_TIMES = (0.0, 1.0, 4.0)
PAPER_WAYPOINTS = ((0.0, 0.1), (0.0, 0.4), (3.14, 0.4))


class PiecewiseLinearPath:
    """theta_r(t): waypoints joined by straight lines, held before and after.

    Between times[i] and times[i+1] the path moves at a constant rate; at a
    waypoint the rate is the one of the segment that starts there (right
    derivative), and it is zero after the last waypoint.
    """

    def __init__(self, times, waypoints):
        times = [float(t) for t in times]
        waypoints = np.asarray(waypoints, dtype=float)
        if waypoints.ndim != 2 or waypoints.shape[0] != len(times) or waypoints.shape[1] < 1:
            raise ValueError(
                "reference needs one (theta1, ..., theta_n) waypoint per time: got "
                f"{len(times)} times and waypoints of shape {waypoints.shape}"
            )
        if len(times) < 1:
            raise ValueError("reference needs at least one waypoint")
        if not all(math.isfinite(t) for t in times) or not np.all(np.isfinite(waypoints)):
            raise ValueError("reference times and waypoints must be finite numbers")
        if any(t1 <= t0 for t0, t1 in zip(times, times[1:], strict=False)):
            raise ValueError(f"reference times must be strictly increasing, got {times}")
        self.times = tuple(times)
        self.waypoints = waypoints
        self.num_joints = waypoints.shape[1]
        points = [tuple(float(v) for v in p) for p in waypoints]
        self._points = points
        self._slopes = [
            tuple(float(v) for v in (waypoints[i + 1] - waypoints[i]) / (times[i + 1] - times[i]))
            for i in range(len(times) - 1)
        ]
        rest = (0.0,) * self.num_joints
        self._held = ((*points[0], *rest), (*points[-1], *rest))  # before and after

    def terms(self, t: float) -> tuple[float, ...]:
        """(theta_r, then its rate) at t, 2n floats (hot-path form)."""
        times = self.times
        if t < times[0]:
            return self._held[0]
        i = bisect.bisect_right(times, t) - 1
        if i >= len(self._slopes):
            return self._held[1]
        slopes = self._slopes[i]
        dt = t - times[i]
        return (*[p + w * dt for p, w in zip(self._points[i], slopes, strict=True)], *slopes)

    def value_and_rate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """theta_r(t) and d theta_r / dt."""
        t = self.terms(t)
        n = self.num_joints
        return np.array(t[:n]), np.array(t[n:])

    def value(self, t: float) -> np.ndarray:
        """theta_r(t)."""
        return self.value_and_rate(t)[0]

    @property
    def end_time(self) -> float:
        """The time of the last waypoint, after which the path is held."""
        return self.times[-1]


def reference_terms(
    transform: Transform | EllipsoidRegion, path: PiecewiseLinearPath, tau: float
) -> tuple:
    """x_r = P(theta_r(tau)) and d x_r / d tau: (x_r1, x_r2, and their tau-rates),
    as floats. With one region and the polar output map P = psi0, x_r =
    (phi_r, r_r), the paper's reference (10), (15).

    The reference is taken through the output map P, not psi (docs/reading.md, section 3
    and 9): the controller drives x = psi(theta) to x_r, so the arm follows
    psi^-1(x_r) = D^-1(theta_r), the reference pushed out of every S1.
    """
    transform = as_transform(transform)
    try:
        return transform.output_terms(*path.terms(tau))
    except ValueError:
        raise ValueError(
            f"the reference passes through theta0 = {transform.center} at tau = {tau}, "
            "where phi is undefined"
        ) from None


class ReferenceGenerator(LeafSystem):
    """The reference of Figure 2, read at the clock tau on its input.

    Outputs x_r = P(theta_r(tau)) with its derivative in tau, for a theta_r
    that follows waypoints piecewise linearly (the default is the paper's
    (38)). P is psi's output map (swerve.systems.composition): for the
    paper, the polar map psi0, so x_r is the reference in the (phi, r)
    coordinate, (10) and (15).

    .. pydrake_system::

        name: ReferenceGenerator
        input_ports:
        - tau
        output_ports:
        - reference
        - theta_r
        - theta_r_state

    - ``tau`` (1): the reference clock, s (the state of FeedforwardTimeScaling).
    - ``reference`` (2n): x_r and its tau-rate, stacked as Drake stacks a
      state: (phi_r, r_r, dphi_r/dtau, dr_r/dtau) for the polar output map,
      rad and rad/s.
    - ``theta_r`` (n): the undeformed joint-space reference theta_r(tau), rad.
    - ``theta_r_state`` (2n): theta_r(tau) and d theta_r / d tau (what the
      baselines track), rad and rad/s.

    n is the number of joints: 2 for the polar output map, any for the
    identity (swerve.systems.composition.Transform's output map P).

    ``transform`` is psi (a Transform) or, for the paper's psi, its one
    EllipsoidRegion. With the polar output map the reference must not pass
    through theta0, where phi is undefined.
    """

    def __init__(
        self, transform: Transform | EllipsoidRegion, path: PiecewiseLinearPath | None = None
    ):
        super().__init__()
        self._transform = as_transform(transform)
        self._path = path if path is not None else PiecewiseLinearPath(PAPER_TIMES, PAPER_WAYPOINTS)
        n = self._path.num_joints
        if n != self._transform.num_joints:
            raise ValueError(f"the reference has {n} joints and psi {self._transform.num_joints}")
        self._n = n
        self._tau = self.DeclareVectorInputPort("tau", 1)
        ticket = {self._tau.ticket()}
        self.DeclareVectorOutputPort(
            "reference", 2 * n, self._calc_reference, prerequisites_of_calc=ticket
        )
        self.DeclareVectorOutputPort("theta_r", n, self._calc_theta_r, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "theta_r_state", 2 * n, self._calc_theta_r_state, prerequisites_of_calc=ticket
        )

    @property
    def path(self) -> PiecewiseLinearPath:
        return self._path

    def _calc_reference(self, context, output):
        tau = float(self._tau.Eval(context)[0])
        output.SetFromVector(reference_terms(self._transform, self._path, tau))

    def _calc_theta_r_state(self, context, output):
        output.SetFromVector(self._path.terms(float(self._tau.Eval(context)[0])))

    def _calc_theta_r(self, context, output):
        tau = float(self._tau.Eval(context)[0])
        output.SetFromVector(self._path.terms(tau)[: self._n])


class Clock(LeafSystem):
    """The reference clock of a controller without time scaling: tau = t.

    The baselines track theta_r(t) itself; this block stands where the
    feedforward time scaling eta's clock (16) would, with none of eta's math.

    .. pydrake_system::

        name: Clock
        output_ports:
        - tau

    - ``tau`` (1): the simulation time, s.
    """

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort(
            "tau",
            1,
            lambda context, output: output.SetFromVector([context.get_time()]),
            prerequisites_of_calc={self.time_ticket()},
        )
