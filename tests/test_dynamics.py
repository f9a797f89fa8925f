"""The URDF arm reproduces the paper's dynamics (docs/reading.md, section 1)."""

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from swerve.diagrams.swerve_diagram import make_controller_plant, make_swerve_diagram

from closed_form import bias, mass_matrix


@pytest.fixture(scope="module")
def plant():
    return make_controller_plant()


def test_structure(plant):
    assert plant.num_positions() == 2
    assert plant.num_velocities() == 2
    assert plant.num_actuated_dofs() == 2
    np.testing.assert_array_equal(plant.MakeActuationMatrix(), np.eye(2))
    for name in ("joint1", "joint2"):
        joint = plant.GetJointByName(name)
        np.testing.assert_array_equal(joint.revolute_axis(), [0, 0, 1])


def test_mass_matrix_and_bias_match_closed_form(plant):
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    rng = np.random.default_rng(1)
    worst_m = worst_k = 0.0
    for _ in range(200):
        theta = rng.uniform(-np.pi, np.pi, 2)
        theta_dot = rng.uniform(-8.0, 8.0, 2)
        plant.SetPositions(context, theta)
        plant.SetVelocities(context, theta_dot)
        M = plant.CalcMassMatrix(context)
        # k = C(theta, theta_dot) theta_dot + d theta_dot - gravity torque (0 here):
        # the inverse dynamics at zero acceleration with the force elements
        # (gravity and joint damping) applied.
        plant.CalcForceElementsContribution(context, forces)
        k = plant.CalcInverseDynamics(context, np.zeros(2), forces)
        M_ref, k_ref = mass_matrix(theta), bias(theta, theta_dot)
        worst_m = max(worst_m, np.max(np.abs(M - M_ref)) / np.max(np.abs(M_ref)))
        worst_k = max(worst_k, np.max(np.abs(k - k_ref)) / max(1.0, np.max(np.abs(k_ref))))
    assert worst_m <= 1e-9, worst_m
    assert worst_k <= 1e-9, worst_k


def test_simulated_plant_has_the_same_dynamics():
    """The diagram's plant (with the obstacle welded in) has M and k of the paper too."""
    swerve = make_swerve_diagram()
    plant = swerve.plant
    context = plant.GetMyMutableContextFromRoot(swerve.diagram.CreateDefaultContext())
    theta, theta_dot = np.array([0.3, -1.1]), np.array([2.0, -3.0])
    plant.SetPositions(context, swerve.arm, theta)
    plant.SetVelocities(context, swerve.arm, theta_dot)
    assert plant.num_positions() == 2  # the obstacle is welded, not floating
    np.testing.assert_allclose(plant.CalcMassMatrix(context), mass_matrix(theta), rtol=1e-12)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    k = plant.CalcInverseDynamics(context, np.zeros(2), forces)
    np.testing.assert_allclose(k, bias(theta, theta_dot), rtol=1e-12)
