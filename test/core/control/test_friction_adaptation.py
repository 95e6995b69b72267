"""Online friction adaptation: the recursion against batch least squares and its theory."""

import math

import numpy as np
import pytest

from sr4c_contour.core.control.friction_adaptation import (
    AdaptationError, AdaptationSettings, FrictionAdaptation)
from sr4c_contour.core.robot.joint_friction import JointFriction

DT_S = 1e-3
PRIOR = JointFriction((0.32, 0.32, 0.192, 0.064, 0.064, 0.032),
                      (0.032, 0.032, 0.024, 0.008, 0.008, 0.008))
TRUE_COULOMB = np.array([0.40, 0.40, 0.24, 0.08, 0.08, 0.04])
TRUE_VISCOUS = np.array([0.040, 0.040, 0.030, 0.010, 0.010, 0.010])
# No guard, so that every sliding sample counts (the guard has its own test).
SETTINGS = AdaptationSettings(memory_s=0.5, prior_std_fraction=0.5, sample_noise_nm=0.01,
                              min_speed_rad_s=0.01, reversal_guard_s=0.0, max_factor=3.0)


def _sliding_velocities(steps: int, seed: int) -> np.ndarray:
    """Velocities that slide (|v| in [0.05, 1] rad/s), a different sign and speed per joint."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * DT_S
    phase = rng.uniform(0.0, 2.0 * math.pi, 6)
    speed = 0.5 + 0.45 * np.sin(2.0 * math.pi * 0.7 * t[:, None] + phase)
    return speed * np.where(rng.random(6) < 0.5, -1.0, 1.0)


def _friction(v: np.ndarray) -> np.ndarray:
    return TRUE_COULOMB * np.tanh(v / PRIOR.smoothing_velocity_rad_s) + TRUE_VISCOUS * v


def _batch_oracle(v: np.ndarray, y: np.ndarray, joint: int, settings: AdaptationSettings
                  ) -> np.ndarray:
    """
    Return the minimiser of the module's objective by numpy's least squares, rows stacked.

    Rows ``sqrt(lam^(k-i)) phi_i / sigma`` against ``sqrt(lam^(k-i)) y_i / sigma`` and the
    prior's two rows ``sqrt(R_0) e_j`` against ``sqrt(R_0) theta_0,j``: an independent way
    (an orthogonal factorisation of the stacked rows) to the same weighted problem.
    """
    lam = math.exp(-DT_S / settings.memory_s)
    k = len(v)
    weights = lam ** np.arange(k - 1, -1, -1) / settings.sample_noise_nm**2
    phi = np.column_stack([np.tanh(v / PRIOR.smoothing_velocity_rad_s), v])
    prior = np.array([PRIOR.coulomb_nm[joint], PRIOR.viscous_nm_s_per_rad[joint]])
    prior_information = 1.0 / (settings.prior_std_fraction * prior) ** 2
    rows = np.vstack([np.sqrt(weights)[:, None] * phi, np.diag(np.sqrt(prior_information))])
    target = np.concatenate([np.sqrt(weights) * y, np.sqrt(prior_information) * prior])
    return np.linalg.lstsq(rows, target, rcond=None)[0]


def test_recursion_equals_the_weighted_least_squares_minimiser():
    """
    After each of 1500 noisy samples the recursion's estimate is the batch minimiser.

    Tolerance: the recursion accumulates rounding over 1500 steps on 2 x 2 systems whose
    condition is ~1e3 (Coulomb against viscous): 1e-9 relative.
    """
    v = _sliding_velocities(1500, 1)
    rng = np.random.default_rng(2)
    y = _friction(v) + 0.01 * rng.standard_normal(v.shape)
    adaptation = FrictionAdaptation(PRIOR, DT_S, SETTINGS)
    for k in range(len(v)):
        assert adaptation.update(v[k], y[k]) == 6
        if k in (0, 9, 99, 1499):
            for joint in range(6):
                oracle = _batch_oracle(v[:k + 1, joint], y[:k + 1, joint], joint, SETTINGS)
                estimate = (adaptation.coulomb_nm[joint],
                            adaptation.viscous_nm_s_per_rad[joint])
                np.testing.assert_allclose(estimate, oracle, rtol=1e-9)


def test_noise_free_error_falls_as_the_theory_says():
    """
    On exact samples the error is ``R_k^-1 R_0 (theta_0 - theta*)`` at every step.

    R_k is built here from the samples (``R_0 + sum lam^(k-i) phi phi^T / sigma^2``), not read
    from the estimator (tolerance: 1e-6 of an error that falls by three decades, rounding of
    the 2 x 2 solves). The Coulomb error falls from the prior's 20 % to below 1 % in 0.6 s
    (the data's information, ~1e4 per sample, outweighs R_0 ~ 40..4e4 at once); the viscous
    one more slowly, its direction being the less excited one at speeds that vary slowly.
    """
    v = _sliding_velocities(600, 3)
    adaptation = FrictionAdaptation(PRIOR, DT_S, SETTINGS)
    lam = math.exp(-DT_S / SETTINGS.memory_s)
    truth = np.column_stack([TRUE_COULOMB, TRUE_VISCOUS])
    prior = np.column_stack([PRIOR.coulomb_nm, PRIOR.viscous_nm_s_per_rad])
    information = [np.diag(1.0 / (0.5 * prior[j]) ** 2) for j in range(6)]
    r0 = [m.copy() for m in information]
    for k in range(len(v)):
        adaptation.update(v[k], _friction(v[k]))
        estimate = np.column_stack([adaptation.coulomb_nm, adaptation.viscous_nm_s_per_rad])
        for j in range(6):
            phi = np.array([np.tanh(v[k, j] / PRIOR.smoothing_velocity_rad_s), v[k, j]])
            information[j] = (lam * information[j] + (1.0 - lam) * r0[j]
                              + np.outer(phi, phi) / SETTINGS.sample_noise_nm**2)
            theory = np.linalg.solve(information[j], r0[j] @ (prior[j] - truth[j]))
            np.testing.assert_allclose(estimate[j] - truth[j], theory, rtol=1e-6,
                                       atol=1e-13)
    assert np.all(np.abs(estimate[:, 0] - TRUE_COULOMB) < 0.01 * TRUE_COULOMB)
    assert np.all(np.abs(estimate - truth) < np.abs(prior - truth))


def test_estimate_covariance_over_noise_draws_matches_the_theory():
    """
    Over noise draws the estimate's covariance is the theory's.

    With noise of standard deviation s on the samples, the estimate's covariance over 300
    draws is ``R_k^-1 (sum lam^(2(k-i)) phi phi^T s^2 / sigma^4) R_k^-1``.

    300 draws estimate a standard deviation to ~4 % (1 / sqrt(2 x 300)); the bound is 15 %.
    """
    v = _sliding_velocities(800, 4)
    lam = math.exp(-DT_S / SETTINGS.memory_s)
    noise = 0.02
    estimates = []
    for seed in range(300):
        rng = np.random.default_rng(100 + seed)
        adaptation = FrictionAdaptation(PRIOR, DT_S, SETTINGS)
        y = _friction(v) + noise * rng.standard_normal(v.shape)
        for k in range(len(v)):
            adaptation.update(v[k], y[k])
        estimates.append(np.column_stack([adaptation.coulomb_nm,
                                          adaptation.viscous_nm_s_per_rad]))
    estimates = np.array(estimates)
    sigma2 = SETTINGS.sample_noise_nm**2
    for j in range(6):
        phi = np.column_stack([np.tanh(v[:, j] / PRIOR.smoothing_velocity_rad_s), v[:, j]])
        w = lam ** np.arange(len(v) - 1, -1, -1)
        prior = np.array([PRIOR.coulomb_nm[j], PRIOR.viscous_nm_s_per_rad[j]])
        information = np.diag(1.0 / (0.5 * prior) ** 2) + (phi.T * w) @ phi / sigma2
        middle = (phi.T * w**2) @ phi * noise**2 / sigma2**2
        inverse = np.linalg.inv(information)
        theory = inverse @ middle @ inverse
        np.testing.assert_allclose(np.std(estimates[:, j], axis=0), np.sqrt(np.diag(theory)),
                                   rtol=0.15)


def test_a_joint_that_barely_moves_keeps_its_prior():
    """
    Below the sliding speed nothing is taken: the estimate stays the prior, bit for bit.

    Joint 2 creeps at 5e-3 rad/s (below min_speed 0.01) with samples far from the prior; the
    others slide and adapt.
    """
    v = _sliding_velocities(500, 5)
    v[:, 1] = 0.005 * np.sin(np.arange(500) * DT_S * 3.0)
    adaptation = FrictionAdaptation(PRIOR, DT_S, SETTINGS)
    for k in range(len(v)):
        assert adaptation.update(v[k], _friction(v[k]) + 0.3) == 5
    assert adaptation.coulomb_nm[1] == PRIOR.coulomb_nm[1]
    assert adaptation.viscous_nm_s_per_rad[1] == PRIOR.viscous_nm_s_per_rad[1]
    assert adaptation.samples[1] == 0 and adaptation.samples[0] == 500


def test_samples_near_a_reversal_are_not_taken():
    """
    Samples near a reversal (or a stop) are not taken.

    A sample counts only after ``reversal_guard_s`` of sliding: per sliding stretch, its
    length minus the guard's steps (a sine of 1 Hz over 2 s: four stretches, from the start and
    from each of three passes through zero).
    """
    settings = AdaptationSettings(reversal_guard_s=0.05, min_speed_rad_s=0.01)
    adaptation = FrictionAdaptation(PRIOR, DT_S, settings)
    t = np.arange(2000) * DT_S
    v = np.tile(0.3 * np.sin(2.0 * math.pi * 1.0 * t)[:, None], (1, 6))  # reverses at 0.5 s
    for k in range(len(t)):
        adaptation.update(v[k], _friction(v[k]))
    sliding = np.abs(v[:, 0]) >= 0.01
    taken, run = np.zeros(len(t), dtype=bool), 0
    for k, s in enumerate(sliding):
        run = run + 1 if s else 0
        taken[k] = run > 50
    # the count per stretch: its length minus the guard's 50 steps
    assert adaptation.samples[0] == taken.sum() == 2000 - 4 * 50 - (~sliding).sum()
    # and the estimate is the minimiser over exactly the samples taken
    for joint in range(6):
        oracle = _batch_oracle(v[taken, joint], _friction(v[taken])[:, joint], joint, settings)
        np.testing.assert_allclose((adaptation.coulomb_nm[joint],
                                    adaptation.viscous_nm_s_per_rad[joint]), oracle, rtol=1e-8)


def test_an_unexcited_direction_stays_at_the_prior():
    """
    A direction the data do not excite keeps the prior.

    At one constant speed the data fix only ``F_c + B v``; along the other direction the
    estimate is the prior's (the minimiser with R_0, by the batch oracle), not a burst.
    """
    v = np.full((3000, 6), 0.2)
    y = _friction(v)
    adaptation = FrictionAdaptation(PRIOR, DT_S, SETTINGS)
    for k in range(len(v)):
        adaptation.update(v[k], y[k])
    for joint in range(6):
        oracle = _batch_oracle(v[:, joint], y[:, joint], joint, SETTINGS)
        np.testing.assert_allclose((adaptation.coulomb_nm[joint],
                                    adaptation.viscous_nm_s_per_rad[joint]), oracle, rtol=1e-8)
    # the excited combination is the true one but for the prior's weight against the data's
    # over the memory: R_0 / (500 / sigma^2) <= 6e4 / 5e6 of the prior's offset, ~2e-4 here
    np.testing.assert_allclose(adaptation.coulomb_nm + 0.2 * adaptation.viscous_nm_s_per_rad,
                               TRUE_COULOMB + 0.2 * TRUE_VISCOUS, rtol=1e-3)
    # while the other direction keeps the prior's ratio of Coulomb to viscous friction,
    # nowhere near the truth's (a burst would leave both far from it)
    assert np.all(adaptation.viscous_nm_s_per_rad < np.array(TRUE_VISCOUS))


def test_the_estimate_is_bounded():
    """Far beyond max_factor times the prior it is clipped there; below zero, at zero."""
    v = _sliding_velocities(500, 6)
    adaptation = FrictionAdaptation(PRIOR, DT_S, SETTINGS)
    sign = np.tanh(v / PRIOR.smoothing_velocity_rad_s)
    for k in range(len(v)):
        y = np.where(np.arange(6) < 3, 10.0, -10.0) * sign[k]
        adaptation.update(v[k], y)
    np.testing.assert_array_equal(adaptation.coulomb_nm[:3], 3.0 * np.array(PRIOR.coulomb_nm[:3]))
    np.testing.assert_array_equal(adaptation.coulomb_nm[3:], 0.0)
    np.testing.assert_array_equal(adaptation.torque(np.zeros(6)), 0.0)


def test_bad_settings_are_refused():
    """Each setting out of range is named."""
    for name, value in (('memory_s', 0.0), ('prior_std_fraction', -1.0),
                        ('sample_noise_nm', math.nan), ('min_speed_rad_s', 0.0),
                        ('reversal_guard_s', -0.1), ('max_factor', 0.5)):
        with pytest.raises(AdaptationError, match=name):
            AdaptationSettings(**{name: value})
    with pytest.raises(AdaptationError, match='dt_s'):
        FrictionAdaptation(PRIOR, 0.0, SETTINGS)
