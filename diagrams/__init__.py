"""The Swerve diagram: factory, scenario and runner."""

from swerve.diagrams.controller import SwerveController, add_swerve_controller
from swerve.diagrams.run import SimulationError, SimulationResult, simulate
from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.swerve_diagram import (
    SwerveDiagram,
    clearance_along,
    make_controller_plant,
    make_swerve_diagram,
)
from swerve.diagrams.variants import VARIANTS

__all__ = [
    "PAPER",
    "SwerveController",
    "add_swerve_controller",
    "VARIANTS",
    "Scenario",
    "SimulationError",
    "SimulationResult",
    "SwerveDiagram",
    "clearance_along",
    "make_controller_plant",
    "make_swerve_diagram",
    "simulate",
]
