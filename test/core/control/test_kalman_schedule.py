"""The time-varying Kalman filter per joint: its covariance against scipy and a simulation."""

import math

import numpy as np
import pytest

from sr4c_contour.core.control.kalman import (
    KalmanObserver, random_walk_covariance, steady_state_kalman)
from sr4c_contour.core.control.kalman_schedule import riccati_step, ScheduledKalmanObserver
from sr4c_contour.core.control.observer import observer_transition, ObserverError
from sr4c_contour.core.robot.inverse_kinematics import DEFAULT_SEED_Q
from sr4c_contour.core.robot.model import RobotModel

DT_S = 1e-3
# The realistic preset's encoder: 17 bits on the motor of a 50:1 drive, 1e-6 rad of noise.
STEP_RAD = 2.0 * math.pi / (2**17 * 50)
VARIANCE = 1e-12 + STEP_RAD**2 / 12.0
ARMATURE = (0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025)


def _scheduled(model, q0, **keys):
    settings = dict(noise_std_rad=1e-6, encoder_step_rad=STEP_RAD, disturbance_noise_nm=0.01,
                    reversal_noise_nm=0.0, reversal_speed_rad_s=0.02)
    settings.update(keys)
    return ScheduledKalmanObserver(model, DT_S, q0, **settings)


@pytest.mark.parametrize('density', [1e-2, 1.0, 1e3])
def test_recursion_from_a_vague_start_converges_to_scipys_dare(density):
    """
    With constant process noise the recursion's prior and gain converge to scipy's DARE ones.

    scipy's solve_discrete_are (an ordered Schur decomposition, through steady_state_kalman)
    is the oracle of the limit; the recursion starts from a covariance 1e6 times too large
    and runs 20000 steps (the slowest pole at the lowest density here is 0.76 per step).
    """
    design = steady_state_kalman(DT_S, density, VARIANCE)
    a = observer_transition(DT_S)
    q = random_walk_covariance(DT_S, density)[None]
    posterior = 1e6 * design.posterior_covariance[None]
    for _ in range(20000):
        gain, posterior = riccati_step(posterior, a, q, VARIANCE)
    np.testing.assert_allclose(gain[0], design.gain, rtol=1e-9, atol=0.0)
    np.testing.assert_allclose(posterior[0], design.posterior_covariance, rtol=1e-9,
                               atol=1e-9 * np.abs(design.posterior_covariance).max())


def test_time_varying_covariance_matches_a_simulated_filter():
    """
    The error of the filter on simulated data has the covariance P+_k at every step.

    Independent of the recursion: 4000 chains of the linear (q, v, w) model start with an
    error drawn from P+_0 (a disturbance of unknown size), are driven by process noise drawn
    from Q_k (Cholesky), whose density is 1 except for steps 60-119 (1e3, a reversal), and
    measured with Gaussian noise of variance R; each is filtered with the gains L_k of
    riccati_step. At steps 1, 5, 61, 70, 121 and 200 the sample covariance of the 4000
    independent errors, scaled by the predicted standard deviations, estimates each entry to
    ~0.016-0.022 (sqrt(1/4000), sqrt(2/4000)); the bound is 0.09 (four of those and more).
    Most checks are in transients (the start, the raised and the lowered noise), where the
    covariance is far from either steady state.
    """
    a = observer_transition(DT_S)
    low, high = (random_walk_covariance(DT_S, s) for s in (1.0, 1e3))
    steady = steady_state_kalman(DT_S, 1.0, VARIANCE)
    start = steady.posterior_covariance + np.diag([0.0, 0.0, 40.0**2])
    rng = np.random.default_rng(17)
    chains = 4000
    x = rng.standard_normal((chains, 3)) @ np.linalg.cholesky(start).T
    estimate = np.zeros((chains, 3))
    posterior = start[None]
    checked = []
    for k in range(1, 201):
        q = high if 60 <= k < 120 else low
        gain, posterior = riccati_step(posterior, a, q[None], VARIANCE)
        x = x @ a.T + rng.standard_normal((chains, 3)) @ np.linalg.cholesky(q).T
        y = x[:, 0] + math.sqrt(VARIANCE) * rng.standard_normal(chains)
        predicted = estimate @ a.T
        estimate = predicted + np.outer(y - predicted[:, 0], gain[0])
        if k in (1, 5, 61, 70, 121, 200):
            error = estimate - x
            sample = error.T @ error / chains
            scale = np.sqrt(np.diag(posterior[0]))
            np.testing.assert_allclose(sample / np.outer(scale, scale),
                                       posterior[0] / np.outer(scale, scale),
                                       rtol=0.0, atol=0.09, err_msg=f'step {k}')
            checked.append(posterior[0, 2, 2])
    # the checks are in the transients: the disturbance's variance far above its steady
    # state (sigma 1) after the start and after the window, on the way up at its start,
    # at its steady state (sigma 1e3) inside it and back at the steady state (sigma 1) after
    low_var = steady.posterior_covariance[2, 2]
    high_var = steady_state_kalman(DT_S, 1e3, VARIANCE).posterior_covariance[2, 2]
    assert checked[0] > 1000 * low_var and checked[1] > 3 * low_var
    assert checked[2] < 0.95 * high_var and checked[3] == pytest.approx(high_var, rel=1e-3)
    assert 10 * low_var < checked[4] < 0.5 * high_var
    assert checked[5] == pytest.approx(low_var, rel=1e-6)


def test_observer_gains_follow_the_schedule_of_the_desired_speed():
    """
    Away from reversals the gains are the steady-state ones, below v_r those of sigma_r.

    The recursion starts at the steady state of sigma_d; held
    below the reversal speed a joint's gain goes to the steady state of sigma_r. The oracles
    are scipy's DARE designs (steady_state_kalman) at the joint's own inertia and the
    steady-state KalmanObserver's gains for sigma_d.
    """
    model = RobotModel(armature_kg_m2=ARMATURE)
    q0 = np.asarray(DEFAULT_SEED_Q, dtype=float)
    observer = _scheduled(model, q0, reversal_noise_nm=0.2)
    steady = KalmanObserver(model, DT_S, q0, noise_std_rad=1e-6, encoder_step_rad=STEP_RAD,
                            disturbance_noise_nm=0.01)
    torque = model.gravity(q0)
    observer.schedule(np.full(6, 0.5))
    for _ in range(3):
        observer.update(q0, torque)
        np.testing.assert_allclose(observer.gain, steady.gain, rtol=1e-9)
    # joints 1 and 4 slow down (desired speed 0.01 < 0.02 rad/s, either sign), the others not
    observer.schedule(np.array([0.5, -0.01, 0.5, 0.5, 0.01, -0.5]))
    for _ in range(3000):
        observer.update(q0, torque)
    for joint in range(6):
        density = ((0.2 if joint in (1, 4) else 0.01) / observer.inertia_kg_m2[joint]) ** 2
        oracle = steady_state_kalman(DT_S, density, VARIANCE)
        np.testing.assert_allclose(observer.gain[joint], oracle.gain, rtol=1e-9)
    assert observer.scheduled and not steady.scheduled


def test_bad_schedule_settings_are_refused():
    """A negative reversal noise or a reversal speed <= 0 names the key."""
    model = RobotModel()
    for key, value in (('reversal_noise_nm', -0.1), ('reversal_speed_rad_s', 0.0)):
        with pytest.raises(ObserverError, match=key):
            _scheduled(model, DEFAULT_SEED_Q, **{key: value})
