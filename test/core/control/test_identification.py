"""Friction fit: recovery on synthetic data, calibrated standard errors, refusals."""

import math

import numpy as np
import pytest
from sr4c_contour.core.control.identification import (
    fit_friction, fit_joint_friction, format_fits, IdentificationError, sliding_mask)

DT = 1e-3
T = np.arange(10000) * DT       # a 10 s lap


def _velocity(t: np.ndarray) -> np.ndarray:
    """Return a joint velocity that goes back and forth (reversals), like one on the lemniscate."""
    return 0.15 * np.sin(2 * math.pi * 0.2 * t) + 0.05 * np.sin(2 * math.pi * 0.7 * t + 1.0)


def _ar1(rng: np.random.Generator, n: int, rho: float, std: float) -> np.ndarray:
    """Return AR(1) noise with lag-one correlation rho and stationary standard deviation std."""
    shocks = rng.normal(0.0, std * math.sqrt(1 - rho * rho), n)
    out = np.empty(n)
    out[0] = rng.normal(0.0, std)
    for k in range(1, n):
        out[k] = rho * out[k - 1] + shocks[k]
    return out


def test_noise_free_data_give_the_parameters_exactly():
    """Without noise on y = F_c tanh(v / v_s) + B v the least squares solution is exact."""
    v = _velocity(T)
    y = 0.4 * np.tanh(v / 1e-3) + 0.04 * v
    fit = fit_joint_friction(v, y, DT, joint='joint_1')
    assert fit.coulomb_nm == pytest.approx(0.4, rel=1e-10)
    assert fit.viscous_nm_s_per_rad == pytest.approx(0.04, rel=1e-8)
    assert not fit.clipped and fit.samples > 8000


def test_standard_errors_are_calibrated_on_correlated_noise():
    """
    The errors fall within one reported standard error about 68 % of the time.

    Over 200 noise draws (AR(1), rho = 0.9).
    With 200 draws the binomial spread of that fraction is sqrt(0.68 0.32 / 200) = 3.3 %, so
    [0.55, 0.80] is four of those either way; without the AR(1) inflation (a factor
    sqrt(19) = 4.4 on the errors) the fraction would be about 27 %.
    """
    rng = np.random.default_rng(7)
    v = _velocity(T[:4000])
    inside = np.zeros(2)
    for _ in range(200):
        y = 0.3 * np.tanh(v / 1e-3) + 0.02 * v + _ar1(rng, len(v), 0.9, 0.01)
        fit = fit_joint_friction(v, y, DT)
        inside += [abs(fit.coulomb_nm - 0.3) < fit.coulomb_std_nm,
                   abs(fit.viscous_nm_s_per_rad - 0.02) < fit.viscous_std_nm_s_per_rad]
        assert 0.85 < fit.residual_autocorrelation < 0.95
    fraction = inside / 200
    assert np.all((fraction > 0.55) & (fraction < 0.80)), fraction


def test_rest_and_reversal_samples_are_left_out():
    """Samples at rest carry static friction (anything): they must not bias the fit."""
    v = _velocity(T)
    v[np.abs(v) < 0.02] = 0.0                           # the joint sticks near reversals
    y = 0.4 * np.tanh(v / 1e-3) + 0.04 * v
    y[v == 0.0] = 0.7 * np.sin(T[v == 0.0] * 50)       # static friction: whatever holds it
    # The observer lags the Coulomb step: corrupt 10 ms after each restart of sliding.
    restart = np.flatnonzero(np.diff((v != 0.0).astype(int)) == 1) + 1
    for k in restart:
        y[k:k + 10] = 0.0
    fit = fit_joint_friction(v, y, DT, guard_s=0.02)
    assert fit.coulomb_nm == pytest.approx(0.4, rel=1e-9)
    assert fit.viscous_nm_s_per_rad == pytest.approx(0.04, rel=1e-7)
    mask = sliding_mask(v, DT, 5e-3, 0.02)
    assert not mask[v == 0.0].any()
    for k in restart:
        assert not mask[k:k + 20].any() and mask[k + 20]


def test_all_joints_and_the_report():
    """fit_friction fits six columns; the table shows each value with its error."""
    v = np.column_stack([_velocity(T + 0.3 * i) for i in range(6)])
    coulomb = np.array([0.4, 0.4, 0.24, 0.08, 0.08, 0.04])
    viscous = np.array([0.04, 0.04, 0.03, 0.01, 0.01, 0.01])
    fits = fit_friction(v, coulomb * np.tanh(v / 1e-3) + viscous * v, DT)
    np.testing.assert_allclose([f.coulomb_nm for f in fits], coulomb, rtol=1e-9)
    np.testing.assert_allclose([f.viscous_nm_s_per_rad for f in fits], viscous, rtol=1e-7)
    text = format_fits(fits)
    assert text.count('+-') == 12 and 'joint_6' in text


def test_joints_that_do_not_slide_both_ways_are_refused():
    """Too few sliding samples, or one direction only, are named errors."""
    v = np.full(2000, 1e-4)
    with pytest.raises(IdentificationError, match='joint_2: only 0 sliding samples'):
        fit_joint_friction(v, v, DT, joint='joint_2')
    v = 0.1 + 0.05 * np.sin(T)
    with pytest.raises(IdentificationError, match='one direction only'):
        fit_joint_friction(v, v, DT)
    with pytest.raises(IdentificationError, match='finite'):
        fit_joint_friction(np.array([np.nan, 1.0]), np.zeros(2), DT)
    with pytest.raises(IdentificationError, match=r'\(n, 6\)'):
        fit_friction(np.zeros((10, 5)), np.zeros((10, 5)), DT)


def test_a_lagging_torque_is_paired_with_the_velocity_it_lags():
    """A torque 7 samples behind the velocity: the lag search finds 7 ms, the fit is exact."""
    v = np.column_stack([_velocity(T + 0.3 * i) for i in range(6)])
    y = 0.4 * np.tanh(v / 1e-3) + 0.04 * v
    lagging = np.vstack([y[:1].repeat(7, axis=0), y[:-7]])     # y(t - 7 ms)
    fits = fit_friction(v, lagging, DT, max_lag_s=0.02)
    assert all(f.lag_s == pytest.approx(0.007) for f in fits)
    np.testing.assert_allclose([f.coulomb_nm for f in fits], 0.4, rtol=1e-9)
    np.testing.assert_allclose([f.viscous_nm_s_per_rad for f in fits], 0.04, rtol=1e-7)
    unaligned = fit_friction(v, lagging, DT)
    # Unaligned, the viscous part is off by B a 7 ms (the guard keeps the Coulomb steps out).
    assert unaligned[0].lag_s == 0.0 and unaligned[0].residual_rms_nm > 1e-5
    assert 'torque 7 ms behind velocity' in format_fits(fits)


def _narrow_band_velocity(t: np.ndarray) -> np.ndarray:
    """Return a velocity that reverses but slides only between about 0.012 and 0.03 rad/s."""
    phase = np.sin(2 * math.pi * 0.2 * t)
    return np.sign(phase) * (0.021 + 0.009 * np.sin(2 * math.pi * 1.3 * t))


def test_a_negative_parameter_is_set_to_its_bound_and_the_other_refitted():
    """
    Issue 25, item 7c: errors in the velocity, correlated with the torque's, drive B negative.

    The observer's velocity and disturbance share their noise. Here the velocity carries
    e_v and the torque -60 e_v (a correlation as strong as a 200 Hz replay's on joint 2), on a
    joint sliding within a narrow band. The joint least-squares solution has B < 0; before,
    B was set to 0 and F_c kept from that solution (0.526 for 0.40 in the issue). Oracle with
    B at 0: F_c alone, the mean of y tanh(v/v_s) over the mean of tanh^2 on the samples.
    """
    rng = np.random.default_rng(4)
    v_true = _narrow_band_velocity(T)
    e_v = rng.normal(0.0, 1.3e-3, T.size)
    v = v_true + e_v
    y = 0.4 * np.sign(v_true) + 0.04 * v_true - 60.0 * e_v
    a, *_ = np.linalg.lstsq(np.column_stack([np.tanh(v / 1e-4), v]), y, rcond=None)
    assert a[1] < 0.0  # the case: the unconstrained viscous term is negative
    fit = fit_joint_friction(v, y, DT, joint='joint_2', smoothing_velocity_rad_s=1e-4)
    mask = sliding_mask(v, DT, 5e-3, 0.1)
    column = np.tanh(v[mask] / 1e-4)
    assert fit.clipped and fit.viscous_nm_s_per_rad == 0.0
    assert fit.coulomb_nm == pytest.approx(float(column @ y[mask] / (column @ column)),
                                           rel=1e-12)
    assert fit.collinearity > 0.95 and not fit.determined
    assert any('viscous friction undetermined (at its bound 0): the joint slides only between'
               in note for note in fit.notes), fit.notes
    assert any(note.startswith('noise-dominated') for note in fit.notes), fit.notes
    assert 'note: joint_2: viscous friction undetermined' in format_fits([fit])


def test_a_well_excited_joint_without_noise_is_determined():
    """The reversing velocity of the other tests: both parameters, no note."""
    v = _velocity(T)
    fit = fit_joint_friction(v, 0.4 * np.tanh(v / 1e-3) + 0.04 * v, DT)
    assert fit.determined and fit.notes == () and fit.collinearity < 0.95
