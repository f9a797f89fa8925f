"""A scenario: the arm, the obstacle, the region, the reference and the gains.

The default Scenario() is the paper's experiment (Section 4, SPEC section 7).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from swerve.systems.control import PAPER_KD, PAPER_KP, check_gains
from swerve.systems.reference import PAPER_TIMES, PAPER_WAYPOINTS, PiecewiseLinearPath
from swerve.systems.region import JointSpaceRegion
from swerve.urdf import ARM_URL

VARIANTS = ("none", "feedforward", "full")
"""The three controllers of SPEC section 7: no time scaling, eta only, eta and s1, s2."""


def check_variant(variant: str) -> str:
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}; got {variant!r}")
    return variant


def _finite_positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Everything a run needs besides the variant. Units: rad, rad/s, m, s.

    Attributes:
        region: S1 and S2 in joint space (theta0, a, b, phi0, k).
        vmax: the joint-rate bound V_max of (19), rad/s.
        gamma: (gamma1, gamma2) of (30)-(31).
        kp, kd: the PD gains of (37) (scalars or one per coordinate).
        reference_times, reference_waypoints: theta_r, piecewise linear
            through the waypoints at those times, held after the last.
        initial_theta, initial_theta_dot: the arm's initial state; theta
            defaults to the first waypoint.
        duration: simulated time, s.
        arm_url: the arm's URDF (a package:// URL or a file path).
        link_radius: radius of the capsules around the link centre lines, m.
        obstacle_center, obstacle_radius: the cylinder's axis (x, y) and
            radius, m.
        control_period: None for the continuous-time controller of the
            paper; a period T, s, for a digital controller sampled every T
            with a zero-order hold on the torque, as on a real rig.
    """

    region: JointSpaceRegion = JointSpaceRegion()
    vmax: float = 5.0
    gamma: tuple[float, float] = (10.0, 5.0)
    kp: float = PAPER_KP
    kd: float = PAPER_KD
    reference_times: tuple[float, ...] = PAPER_TIMES
    reference_waypoints: tuple[tuple[float, float], ...] = PAPER_WAYPOINTS
    initial_theta: tuple[float, float] | None = None
    initial_theta_dot: tuple[float, float] = (0.0, 0.0)
    duration: float = 6.0
    arm_url: str = ARM_URL
    link_radius: float = 0.21
    obstacle_center: tuple[float, float] = (0.0, 0.70)
    obstacle_radius: float = 0.09
    control_period: float | None = None

    def __post_init__(self):
        _finite_positive("vmax", self.vmax)
        _finite_positive("duration", self.duration)
        _finite_positive("link_radius", self.link_radius)
        _finite_positive("obstacle_radius", self.obstacle_radius)
        if self.control_period is not None:
            _finite_positive("control_period", self.control_period)
        gamma = tuple(self.gamma)
        if len(gamma) != 2 or not all(
            isinstance(g, (int, float)) and math.isfinite(g) and g >= 0 for g in gamma
        ):
            raise ValueError(f"gamma must be two finite numbers >= 0, got {self.gamma!r}")
        check_gains(self.kp, self.kd)
        path = self.path()  # validates the waypoints
        for name in ("initial_theta_dot", "obstacle_center") + (
            ("initial_theta",) if self.initial_theta is not None else ()
        ):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (2,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be two finite numbers, got {getattr(self, name)!r}")
        del path

    def path(self) -> PiecewiseLinearPath:
        """theta_r as a PiecewiseLinearPath."""
        return PiecewiseLinearPath(self.reference_times, self.reference_waypoints)

    def theta_initial(self) -> np.ndarray:
        if self.initial_theta is None:
            return np.array(self.reference_waypoints[0], dtype=float)
        return np.array(self.initial_theta, dtype=float)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (None values are ignored)."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})


PAPER = Scenario()
"""The paper's experiment: (38), V_max = 5, (gamma1, gamma2) = (10, 5), 6 s."""
