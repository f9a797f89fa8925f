"""The Swerve diagram: factory, scenario and runner."""

from swerve.diagrams.run import SimulationError, SimulationResult, simulate
from swerve.diagrams.scenario import PAPER, VARIANTS, Scenario
from swerve.diagrams.swerve_diagram import (
    SwerveDiagram,
    clearance_along,
    make_controller_plant,
    make_swerve_diagram,
)

__all__ = [
    "PAPER",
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
