"""The paper's Figure 2 blocks as pydrake LeafSystems, and the math they wrap.

Math (plain functions, no Drake): ``region`` (mu, nu, psi, psi^-1, J, h) and
``scaling`` (the feedforward s and the feedback s1, s2, a, B).
"""

from swerve.systems.clearance import ClearanceMonitor
from swerve.systems.control import LinearizingTorque, PdController
from swerve.systems.reference import PiecewiseLinearPath, ReferenceGenerator
from swerve.systems.region import JointSpaceRegion
from swerve.systems.time_scaling import FeedbackTimeScaling, FeedforwardTimeScaling
from swerve.systems.transform import CoordinateTransform

__all__ = [
    "ClearanceMonitor",
    "CoordinateTransform",
    "FeedbackTimeScaling",
    "FeedforwardTimeScaling",
    "JointSpaceRegion",
    "LinearizingTorque",
    "PdController",
    "PiecewiseLinearPath",
    "ReferenceGenerator",
]
