"""The model-based joint observer: pole placement against scipy, estimates on the real model."""

import math

import numpy as np
import pytest
from scipy import signal

from sr4c_contour.core.control.gains import joint_pd_gains, JointPdGains
from sr4c_contour.core.control.observer import (
    JointObserver, observer_gain, observer_transition, ObserverError)
from sr4c_contour.core.robot.inverse_kinematics import DEFAULT_SEED_Q
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.plant import SimulatedPlant
from sr4c_contour.core.sim.plant_presets import ideal_plant_config

DT_S = 1e-3
C = np.array([[1.0, 0.0, 0.0]])


@pytest.mark.parametrize('poles', [(0.5, 0.6, 0.7), (0.3 + 0.2j, 0.3 - 0.2j, 0.8),
                                   (0.05, 0.1, 0.95)])
def test_gain_matches_scipy_pole_placement(poles):
    """Ackermann on (A, C A) gives the gain scipy's place_poles finds for the dual system."""
    a = observer_transition(DT_S)
    gain = observer_gain(DT_S, poles)
    # (I - L C) A = A - L (C A): the observer of the pair (A, C A); dual: A^T - (C A)^T L^T.
    oracle = signal.place_poles(a.T, (C @ a).T, poles).gain_matrix.ravel()
    np.testing.assert_allclose(gain, oracle, rtol=1e-9, atol=0.0)


def test_default_poles_are_a_triple_pole_at_the_bandwidth():
    """All three eigenvalues at exp(-2 pi f dt): the characteristic polynomial is (z - p)^3."""
    f_hz = 200.0
    observer = JointObserver(RobotModel(), DT_S, f_hz, DEFAULT_SEED_Q)
    a = observer_transition(DT_S)
    closed = (np.eye(3) - np.outer(observer.gain, C[0])) @ a
    p = math.exp(-2.0 * math.pi * f_hz * DT_S)
    # Polynomial coefficients are well conditioned even where a triple root is not.
    np.testing.assert_allclose(np.poly(closed), np.poly([p, p, p]), rtol=0.0, atol=1e-12)


def test_bad_parameters_are_refused():
    """Unstable poles, a bad period or bandwidth are refused with the value."""
    with pytest.raises(ObserverError, match='inside the unit circle'):
        observer_gain(DT_S, (0.5, 0.5, 1.2))
    with pytest.raises(ObserverError, match='dt_s'):
        observer_gain(0.0, (0.5, 0.5, 0.5))
    with pytest.raises(ObserverError, match='bandwidth_hz'):
        JointObserver(RobotModel(), DT_S, -3.0, DEFAULT_SEED_Q)


def _observe_unknown_torque(dt_s: float):
    """Drive the ideal plant with u + d, the observer with u; return its errors over time."""
    model = RobotModel()
    q0 = np.array([0.0, 0.1, -0.2, 0.1, 0.7, 0.0])
    plant = SimulatedPlant(RobotModel(), ideal_plant_config(20000.0), q0)
    observer = JointObserver(model, dt_s, 100.0, q0)
    kp, kd = joint_pd_gains(model, q0, JointPdGains(bandwidth_hz=5.0))
    errors_d, errors_v = [], []
    for k in range(int(round(0.6 / dt_s))):
        wave = np.sin(2.0 * math.pi * 1.5 * k * dt_s) * np.array([0.2, 0.2, 0.2, 0.1, 0.1, 0.1])
        u = model.gravity(plant.q) + kp * (q0 + wave - plant.q) - kd * plant.v
        plant.step(u + D_TRUE, dt_s)
        observer.update(plant.measure(), u)
        errors_d.append(observer.disturbance_nm - D_TRUE)
        errors_v.append(observer.velocity_rad_s - plant.v)
    return np.array(errors_d), np.array(errors_v)


D_TRUE = np.array([0.3, -0.4, 0.2, 0.05, -0.06, 0.02])


def test_observer_finds_an_unknown_constant_torque_and_the_true_velocity():
    """
    The plant gets u + d with d unknown to the observer: the estimate converges to d.

    The plant is the ideal one (exact encoders, no delay, 20 kHz) on the same rigid-body
    model, driven by a joint PD (5 Hz) around a sinusoid, so every joint moves; the driving
    torque u is known to the observer, d is not. What is left after the transient is the
    observer's discretisation error (the acceleration is held over a period while the plant's
    changes), first order in the period: halving it halves the error.
    """
    errors_d, errors_v = _observe_unknown_torque(1e-3)
    half_d, _ = _observe_unknown_torque(0.5e-3)
    # it did have to find d: at the start the error was d itself
    np.testing.assert_allclose(errors_d[0], -D_TRUE, rtol=0.2, atol=0.02)
    # after 0.3 s (30 time constants of the 100 Hz poles) only discretisation error is left
    settled, settled_half = np.abs(errors_d[300:]).max(), np.abs(half_d[600:]).max()
    assert settled < 0.03 * np.abs(D_TRUE).max()
    assert 1.6 < settled / settled_half < 2.6  # first order in the period
    # rad/s against joint speeds up to 1.9 rad/s (0.2 rad at 1.5 Hz): 0.05 %
    assert np.abs(errors_v[300:]).max() < 1e-3
