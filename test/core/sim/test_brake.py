"""The safe-state brake: energy decay bound, standstill under stiction, input checks."""

import math

import numpy as np
import pytest
from scipy.linalg import eigh
from sr4c_contour.core.control.estimation import VelocityEstimator
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.brake import brake_damping, safe_torque
from sr4c_contour.core.sim.plant import PlantInputError, SimulatedPlant
from sr4c_contour.core.sim.plant_presets import ideal_plant_config, realistic_plant_config

Q_WORK = np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.0])
CONTROL_S = 1e-3


def test_safe_torque_brings_the_ideal_arm_to_rest_at_the_energy_bound():
    """
    Under g(q) - D v the kinetic energy decays at least as exp(-2 int mu dt).

    dT/dt = -v' D v <= -2 mu(q) T with mu(q) the smallest generalised eigenvalue of (D, M(q))
    (the Coriolis terms do no work). Holding the torque for a control step of 1 ms against a
    time constant of 50 ms changes the rate by O(dt / tau) = 2 %; 20 % is allowed.
    """
    model = RobotModel()
    plant = SimulatedPlant(model, ideal_plant_config(10000.0), Q_WORK,
                           np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0]))
    damping = brake_damping(model, Q_WORK, 0.05)
    start = 0.5 * plant.v @ model.dynamics(plant.q, plant.v).mass_matrix @ plant.v
    exponent = 0.0
    for _ in range(1500):
        q, v = plant.q, plant.v
        mass = model.dynamics(q, v).mass_matrix
        exponent += 2.0 * eigh(np.diag(damping), mass, eigvals_only=True).min() * CONTROL_S
        plant.step(safe_torque(model, q, v, damping), CONTROL_S)
        kinetic = 0.5 * plant.v @ model.dynamics(plant.q, plant.v).mass_matrix @ plant.v
        assert kinetic <= start * math.exp(-0.8 * exponent) * (1 + 1e-9)
    rest = plant.q
    for _ in range(500):
        plant.step(safe_torque(model, plant.q, plant.v, damping), CONTROL_S)
    assert np.abs(plant.v).max() < 1e-6
    assert np.abs(plant.q - rest).max() < 1e-6


def test_safe_torque_stops_the_realistic_arm_from_measurements():
    """
    With every non-ideality, the brake on measured q and estimated v stops the arm for good.

    Once the damping torque on the estimate's quantisation noise (D v_noise, ~1e-2 N m) is
    below the stiction F_c, every joint sticks: the arm must stand still to the last bit.
    """
    model = RobotModel()
    plant = SimulatedPlant(model, realistic_plant_config(10000.0, seed=2), Q_WORK,
                           np.array([1.0, -1.0, 1.0, 2.0, -2.0, 2.0]))
    damping = brake_damping(model, Q_WORK, 0.05)
    estimator = VelocityEstimator(CONTROL_S, 200.0)
    estimator.reset(plant.measure(), plant.v)
    for _ in range(500):
        q_measured = plant.measure()
        plant.step(safe_torque(model, q_measured, estimator.update(q_measured), damping),
                   CONTROL_S)
    assert np.array_equal(plant.v, np.zeros(6)), 'stiction must have caught every joint'
    rest = plant.q
    for _ in range(1000):
        q_measured = plant.measure()
        plant.step(safe_torque(model, q_measured, estimator.update(q_measured), damping),
                   CONTROL_S)
    assert np.array_equal(plant.q, rest)
    assert plant.friction_fallbacks == 0
    assert np.all(model.within_limits(plant.q))


def test_safe_torque_and_brake_damping_validate_inputs():
    """Negative damping, bad shapes and non-positive time constants are refused."""
    model = RobotModel()
    with pytest.raises(PlantInputError, match='damping must be finite and >= 0'):
        safe_torque(model, Q_WORK, np.zeros(6), -1.0)
    with pytest.raises(PlantInputError, match=r'v must have shape \(6,\)'):
        safe_torque(model, Q_WORK, np.zeros(3), 1.0)
    with pytest.raises(PlantInputError, match='time_constant_s must be > 0'):
        brake_damping(model, Q_WORK, 0.0)
    np.testing.assert_allclose(safe_torque(model, Q_WORK, np.ones(6), 2.0),
                               model.gravity(Q_WORK) - 2.0)
