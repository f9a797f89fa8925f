"""The paper's Figure 2 blocks as pydrake LeafSystems, and the math they wrap.

Math (plain functions, no Drake): ``ellipsoid`` (the one region and its
squeeze D), ``composition`` (psi = P o D with the output map P as an object),
``region`` (the paper's closed forms, psi's 2 x 2 kernels) and ``scaling``
(the feedforward s and the feedback s1, s2, a, B).
"""

from swerve.systems.clearance import ClearanceMonitor
from swerve.systems.composition import IdentityMap, PolarMap, Transform
from swerve.systems.control import LinearizingTorque, PdController
from swerve.systems.ellipsoid import PAPER_REGION, EllipsoidRegion
from swerve.systems.reference import PiecewiseLinearPath, ReferenceGenerator
from swerve.systems.time_scaling import FeedbackTimeScaling, FeedforwardTimeScaling
from swerve.systems.transform import CoordinateTransform

__all__ = [
    "ClearanceMonitor",
    "CoordinateTransform",
    "FeedbackTimeScaling",
    "FeedforwardTimeScaling",
    "EllipsoidRegion",
    "IdentityMap",
    "LinearizingTorque",
    "PAPER_REGION",
    "PdController",
    "PiecewiseLinearPath",
    "PolarMap",
    "ReferenceGenerator",
    "Transform",
]
