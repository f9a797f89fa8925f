"""Swerve's models, reachable through Drake's package map as ``package://swerve/``."""

import os

from pydrake.multibody.parsing import PackageMap

PACKAGE_NAME = "swerve"
MODELS_DIR = os.path.dirname(os.path.abspath(__file__))
ARM_URL = "package://swerve/two_link_arm.urdf"
OBSTACLE_URL = "package://swerve/obstacle.urdf"
TIP_FRAME = "swerve_tip"
"""The frame Swerve adds at every arm's tip (swerve.diagrams.scene.add_tip_frame)."""


def add_package(package_map: PackageMap) -> None:
    """Registers ``package://swerve/`` (this folder) with a Drake PackageMap."""
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, MODELS_DIR)
