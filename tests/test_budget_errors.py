"""A command's wall-time budget that runs out inside a model check is the
budget's end, never blamed on the user's model (both checks that turn Drake's
RuntimeError into a refusal of arm.urdf let it through)."""

import dataclasses

import numpy as np
import pytest

from swerve.diagrams import arm_model, fitting
from swerve.diagrams.budget import WallTimeExceeded
from swerve.diagrams.scenario import PAPER


class _Plant:
    """A stand-in for the plant whose mass matrix the budget interrupts."""

    def __init__(self, plant):
        self._plant = plant

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def CalcMassMatrix(self, context):
        raise WallTimeExceeded("the command took more than its budget")


def test_the_dynamics_check_lets_the_budgets_end_through():
    model = arm_model.load_model(PAPER.arm)
    interrupted = dataclasses.replace(model, plant=_Plant(model.plant))
    with pytest.raises(WallTimeExceeded):
        arm_model.check_dynamics(interrupted, PAPER.arm, np.zeros(2))


def test_building_the_diagram_lets_the_budgets_end_through(monkeypatch):
    def interrupted(*args, **kwargs):
        raise WallTimeExceeded("the command took more than its budget")

    monkeypatch.setattr(fitting, "make_swerve_diagram", interrupted)
    with pytest.raises(WallTimeExceeded):
        fitting.check_scenario(PAPER)
