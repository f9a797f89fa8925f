"""The exact joint-space obstacle, measured with the geometry engine.

The paper draws S1 as an ellipse (35) fitted to the joint-space image of the
padded obstacle region (34). Here the exact image is measured: the arm is
posed on a grid of joint angles and SceneGraph's signed distance between the
link capsules and the obstacle cylinder says which poses collide.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram
from swerve.systems.region import in_s1


@dataclasses.dataclass
class JointSpaceObstacle:
    """Clearance on a grid theta1 x theta2 and how well S1 covers its collisions.

    Attributes:
        theta1, theta2: the grid axes, rad (theta1 centred on theta0).
        clearance: signed distance, m, shape (len(theta1), len(theta2)).
        in_s1: whether each grid point lies in an ellipse S1 (of any region).
    """

    theta1: np.ndarray
    theta2: np.ndarray
    clearance: np.ndarray
    in_s1: np.ndarray

    @property
    def colliding(self) -> np.ndarray:
        return self.clearance < 0.0

    @property
    def coverage(self) -> float:
        """The share of colliding grid points that lie inside S1."""
        colliding = self.colliding
        return float(np.count_nonzero(colliding & self.in_s1) / max(1, np.count_nonzero(colliding)))

    @property
    def s1_free_share(self) -> float:
        """The share of S1's grid points that do not collide (the fit's slack)."""
        return float(
            np.count_nonzero(self.in_s1 & ~self.colliding) / max(1, np.count_nonzero(self.in_s1))
        )


def measure_joint_space_obstacle(scenario: Scenario = PAPER, grid: int = 240) -> JointSpaceObstacle:
    """Poses the arm on a grid x grid grid over the whole torus of joint angles."""
    if grid < 2:
        raise ValueError(f"grid must be >= 2, got {grid}")
    swerve = make_swerve_diagram(scenario)
    region = scenario.regions[0]
    theta1 = region.theta0[0] + np.linspace(-math.pi, math.pi, grid, endpoint=False)
    theta2 = region.theta0[1] + np.linspace(-math.pi, math.pi, grid, endpoint=False)
    poses = np.stack(np.meshgrid(theta1, theta2, indexing="ij"), axis=-1).reshape(-1, 2)
    clearance = clearance_along(swerve, poses).reshape(grid, grid)
    inside = np.array([any(in_s1(r, t) for r in scenario.regions) for t in poses])
    return JointSpaceObstacle(theta1, theta2, clearance, inside.reshape(grid, grid))
