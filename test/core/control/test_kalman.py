"""The steady-state Kalman filter per joint: gains and covariances against independent oracles."""

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy import linalg

from sr4c_contour.core.control.kalman import (
    KalmanObserver, measurement_variance, random_walk_covariance, steady_state_kalman)
from sr4c_contour.core.control.observer import observer_transition, ObserverError
from sr4c_contour.core.robot.inverse_kinematics import DEFAULT_SEED_Q
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.plant import SimulatedPlant
from sr4c_contour.core.sim.plant_config import PlantConfig

DT_S = 1e-3
C = np.array([[1.0, 0.0, 0.0]])
# The realistic preset's encoder: 17 bits on the motor of a 50:1 drive, 1e-6 rad of noise.
STEP_RAD = 2.0 * math.pi / (2**17 * 50)
VARIANCE = 1e-12 + STEP_RAD**2 / 12.0
ARMATURE = (0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025)


@pytest.mark.parametrize('density', [1e-3, 1.0, 1e4])
def test_process_noise_is_van_loans_discretisation(density):
    """Q equals Van Loan's matrix-exponential discretisation of the continuous random walk."""
    a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    g = np.array([[0.0], [0.0], [1.0]])
    block = np.zeros((6, 6))
    block[:3, :3] = -a_c
    block[:3, 3:] = density * g @ g.T
    block[3:, 3:] = a_c.T
    phi = linalg.expm(block * DT_S)
    oracle = phi[3:, 3:].T @ phi[:3, 3:]
    # The entries span dt^5/20 .. dt (13 decades); expm is accurate to rounding of the largest.
    np.testing.assert_allclose(random_walk_covariance(DT_S, density), oracle, rtol=1e-9,
                               atol=1e-12 * density * DT_S)
    # and the discrete transition is the exact one of the same continuous model
    np.testing.assert_allclose(phi[3:, 3:].T, observer_transition(DT_S), rtol=0, atol=1e-15)


def _riccati_by_iteration(density: float, variance: float) -> np.ndarray:
    """Iterate the Kalman filter's covariance recursion from a vague start to its fixed point."""
    a = observer_transition(DT_S)
    q = random_walk_covariance(DT_S, density)
    prior = np.diag([1e-6, 1e-2, 1e2])
    for _ in range(200000):
        gain = prior[:, 0] / (prior[0, 0] + variance)
        posterior = (np.eye(3) - np.outer(gain, C[0])) @ prior
        new = a @ posterior @ a.T + q
        if np.allclose(new, prior, rtol=1e-13, atol=0.0):
            return new
        prior = new
    raise AssertionError('the Riccati recursion did not converge')


@pytest.mark.parametrize('density', [1e-2, 1.0, 1e3])
def test_gain_is_the_fixed_point_of_the_kalman_recursion(density):
    """
    The DARE solution of scipy equals the limit of the time-varying filter's covariance recursion.

    The recursion is a different algorithm (a fixed-point iteration of predict and correct,
    the filter as it runs from a vague start) from scipy's (an ordered Schur decomposition of
    the symplectic pencil). Both agree to 1e-11 relative: the iteration stops at 1e-13 change
    per step and contracts near its fixed point by the square of the slowest pole (0.76 at the
    lowest density here), so it is within ~5e-13 of its limit; the DARE's residual is at
    rounding, 1e-12 of its largest term (1e-14 measured).
    """
    design = steady_state_kalman(DT_S, density, VARIANCE)
    oracle = _riccati_by_iteration(density, VARIANCE)
    np.testing.assert_allclose(design.prior_covariance, oracle, rtol=1e-11, atol=0.0)
    np.testing.assert_allclose(design.gain, oracle[:, 0] / (oracle[0, 0] + VARIANCE),
                               rtol=1e-11, atol=0.0)
    # the DARE itself, written out: residual at rounding of its largest term
    a, p, q = observer_transition(DT_S), design.prior_covariance, random_walk_covariance(
        DT_S, density)
    residual = (a @ p @ a.T - np.outer(a @ p[:, 0], a @ p[:, 0]) / (p[0, 0] + VARIANCE)
                + q - p)
    assert np.abs(residual).max() <= 1e-12 * np.abs(a @ p @ a.T).max()


def _lyapunov(transition: np.ndarray, noise: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """
    Solve ``X = F X F^T + N`` with scipy, in coordinates scaled by ``scale`` per state.

    The entries of X span ~9 decades (rad^2 to (rad/s^2)^2); scaled to order one the direct
    solve is well conditioned (unscaled, scipy warns of rcond ~ 1e-19).
    """
    inverse = np.diag(1.0 / scale)
    x = linalg.solve_discrete_lyapunov(inverse @ transition @ np.diag(scale),
                                       inverse @ noise @ inverse)
    return np.diag(scale) @ x @ np.diag(scale)


def test_kalman_gain_minimises_the_error_covariance():
    """
    No other stable gain has a steady error covariance of smaller trace.

    The steady error covariance of any other stable gain has a larger trace, and P+ is the
    covariance of the Kalman gain's own error recursion.

    For a gain L the error obeys ``e+ = (I - L C)(A e + w) - L v``, whose steady covariance is
    the discrete Lyapunov solution of ``X = F X F^T + (I - L C) Q (I - L C)^T + L R L^T``
    (scipy's solve_discrete_lyapunov). The Kalman gain gives P+ and the least trace.
    """
    density = 1.0
    design = steady_state_kalman(DT_S, density, VARIANCE)
    a, q = observer_transition(DT_S), random_walk_covariance(DT_S, density)

    scale = np.sqrt(np.diag(design.posterior_covariance))

    def steady(gain):
        correction = np.eye(3) - np.outer(gain, C[0])
        noise = correction @ q @ correction.T + VARIANCE * np.outer(gain, gain)
        return _lyapunov(correction @ a, noise, scale)

    np.testing.assert_allclose(steady(design.gain), design.posterior_covariance, rtol=1e-9,
                               atol=0.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        other = design.gain * (1.0 + 0.2 * rng.standard_normal(3))
        # P+ is the least in the matrix sense: every weighted trace of another gain's
        # covariance is larger, e.g. the one that weighs q, v and w by their own scale
        excess = np.linalg.eigvalsh((steady(other) - design.posterior_covariance)
                                    / np.outer(scale, scale))
        assert excess.min() > -1e-9 and excess.max() > 1e-6


def test_posterior_covariance_matches_a_simulated_filter():
    """
    The error of the filter on simulated data has the covariance P+.

    Independent of the design: a linear plant of (q, v, w) driven by process noise drawn from
    Q (Cholesky) and measured with Gaussian noise of variance R, filtered by predict and
    correct with the design's gain, 400 independent chains for 1500 steps (the first 500
    dropped: the filter starts at the truth, P+ is a steady state). The sample covariance of
    the error over 400 x 1000 correlated samples (correlation over ~10 steps at these poles:
    ~4e4 independent ones) estimates a variance to ~0.7 % (sqrt(2 / 4e4)); the bound is 4 %.
    """
    density = 1.0
    design = steady_state_kalman(DT_S, density, VARIANCE)
    a, q = observer_transition(DT_S), random_walk_covariance(DT_S, density)
    rng = np.random.default_rng(11)
    chains, steps, dropped = 400, 1500, 500
    root = np.linalg.cholesky(q)
    x = np.zeros((chains, 3))
    estimate = np.zeros((chains, 3))
    errors = []
    for k in range(steps):
        x = x @ a.T + rng.standard_normal((chains, 3)) @ root.T
        y = x[:, 0] + math.sqrt(VARIANCE) * rng.standard_normal(chains)
        predicted = estimate @ a.T
        estimate = predicted + np.outer(y - predicted[:, 0], design.gain)
        if k >= dropped:
            errors.append(estimate - x)
    errors = np.concatenate(errors)
    sample = errors.T @ errors / len(errors)
    scale = np.sqrt(np.diag(design.posterior_covariance))
    np.testing.assert_allclose(sample / np.outer(scale, scale),
                               design.posterior_covariance / np.outer(scale, scale),
                               rtol=0.0, atol=0.04)


def test_observer_velocity_error_matches_its_noise_covariance_on_the_arm():
    """
    The Kalman observer on the real arm model: its velocity error from encoder noise alone.

    The ideal plant (no friction, no delay, 10 kHz) holds q0 under a joint PD on the true
    state plus gravity; its encoder adds Gaussian noise of sigma = 1e-6 rad (no quantisation);
    the observer is told the applied torque exactly. With no process noise the error of each
    joint obeys ``e+ = F e - L v`` (F = (I - L C) A), whose steady covariance is the Lyapunov
    solution of ``X = F X F^T + sigma^2 L L^T``. 20000 steps (correlated over a few steps at
    these poles: > 3000 independent samples, a variance to ~2.5 %); the bound is 8 %, which
    also covers the arm's gravity stiffness that the per-joint model leaves out (below 0.1 %
    of the observer's own dynamics, see the module of the observer).
    """
    sigma = 1e-6
    model = RobotModel(armature_kg_m2=ARMATURE)
    q0 = np.asarray(DEFAULT_SEED_Q, dtype=float)
    plant = SimulatedPlant(RobotModel(armature_kg_m2=ARMATURE),
                           PlantConfig(rate_hz=10000.0, noise_std_rad=sigma, seed=5), q0)
    observer = KalmanObserver(model, DT_S, plant.measure(), noise_std_rad=sigma,
                              encoder_step_rad=0.0, disturbance_noise_nm=0.05)
    errors = []
    for k in range(20000):
        u = model.gravity(plant.q) + 50.0 * (q0 - plant.q) - 2.0 * plant.v
        plant.step(u, DT_S)
        observer.update(plant.measure(), u)
        if k >= 1000:
            errors.append(observer.velocity_rad_s - plant.v)
    measured = np.var(np.array(errors), axis=0)
    predicted = []
    for design in observer.designs:
        correction = (np.eye(3) - np.outer(design.gain, C[0])) @ observer_transition(DT_S)
        x = _lyapunov(correction, sigma**2 * np.outer(design.gain, design.gain),
                      np.sqrt(np.diag(design.posterior_covariance)))
        predicted.append(x[1, 1])
    np.testing.assert_allclose(measured, predicted, rtol=0.08)


def test_each_joint_gets_the_filter_of_its_own_inertia():
    """Joint i is designed for S_i = (sigma_d / M_ii)^2, M from Pinocchio's CRBA at q0."""
    model = RobotModel(armature_kg_m2=ARMATURE)
    q0 = np.asarray(DEFAULT_SEED_Q, dtype=float)
    observer = KalmanObserver(model, DT_S, q0, noise_std_rad=1e-6, encoder_step_rad=STEP_RAD,
                              disturbance_noise_nm=0.02)
    inertia = np.diag(pin.crba(model.model, model.data, q0))
    assert observer.gain.shape == (6, 3)
    for i in range(6):
        oracle = steady_state_kalman(DT_S, (0.02 / inertia[i]) ** 2, VARIANCE)
        np.testing.assert_allclose(observer.gain[i], oracle.gain, rtol=1e-12)
    assert observer.measurement_variance_rad2 == pytest.approx(VARIANCE, rel=1e-15)
    # a lighter joint has a faster filter: the wrist's poles are above the shoulder's
    assert observer.designs[5].poles_hz(DT_S)[0] > observer.designs[0].poles_hz(DT_S)[0]


def test_bad_noise_settings_are_refused():
    """A negative noise, no noise at all, or a non-positive process noise name the value."""
    model = RobotModel()
    with pytest.raises(ObserverError, match='noise_std_rad'):
        measurement_variance(-1e-6, STEP_RAD)
    with pytest.raises(ObserverError, match='measurement noise or an encoder step'):
        measurement_variance(0.0, 0.0)
    with pytest.raises(ObserverError, match='disturbance_noise_nm'):
        KalmanObserver(model, DT_S, DEFAULT_SEED_Q, noise_std_rad=1e-6,
                       encoder_step_rad=STEP_RAD, disturbance_noise_nm=0.0)
    with pytest.raises(ObserverError, match='spectral_density'):
        random_walk_covariance(DT_S, -1.0)
