"""Velocity estimator: frequency response, group delay, quantisation noise, determinism."""

import math

import numpy as np
import pytest
from scipy import signal
from sr4c_contour.core.control.estimation import EstimatorError, VelocityEstimator

DT = 1e-3
CUTOFF = 200.0


def _filter_coefficients(dt: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Position-to-velocity transfer function written out independently: b(z) / a(z)."""
    a = math.exp(-2 * math.pi * cutoff_hz * dt)
    return np.array([1 - a, -(1 - a)]) / dt, np.array([1.0, -a])


def _run(estimator: VelocityEstimator, positions: np.ndarray) -> np.ndarray:
    return np.array([estimator.update(q) for q in positions])


def test_sine_amplitude_and_phase_match_the_analytic_response():
    """
    On sines of six frequencies the steady estimate is |G| omega A cos(omega t + phi + arg G).

    G = H(e^{j omega dt}) / (j omega) from scipy.signal.freqz on the difference equation; the
    transient decays as a^n (a = 0.28), gone after 1000 samples, so the match is to rounding
    (1e-9 of the amplitude).
    """
    frequencies = np.array([0.5, 5.0, 20.0, 50.0, 120.0, 300.0])
    amplitude = np.array([0.3, 0.1, 0.02, 0.01, 0.003, 0.001])
    phase = np.linspace(0.1, 2.0, 6)
    t = np.arange(2000) * DT
    positions = amplitude * np.sin(2 * np.pi * frequencies * t[:, None] + phase)
    estimator = VelocityEstimator(DT, CUTOFF, q0=positions[0])
    estimate = _run(estimator, positions[1:])
    b, a = _filter_coefficients(DT, CUTOFF)
    omega = 2 * np.pi * frequencies
    _, h = signal.freqz(b, a, worN=omega * DT)
    gain = h / (1j * omega)
    expected = (np.abs(gain) * omega * amplitude
                * np.cos(omega * t[1:, None] + phase + np.angle(gain)))
    tail = slice(1000, None)
    np.testing.assert_allclose(estimate[tail], expected[tail], rtol=0.0,
                               atol=1e-9 * (omega * amplitude).max())
    for f, g in zip(frequencies, gain):
        assert estimator.frequency_response(f) == pytest.approx(g, rel=1e-12)
    # The response is a real low-pass: near unity at 0.5 Hz, visibly attenuated at 300 Hz.
    assert abs(gain[0]) == pytest.approx(1.0, abs=1e-4) and abs(gain[-1]) < 0.7


def test_group_delay_matches_scipy_and_the_ramp_lag():
    """
    The documented delay dt/2 + a dt/(1 - a) is the DC group delay, and the lag of a ramp.

    For q = alpha t^2 / 2 the backward difference is alpha (t - dt/2) exactly and the low-pass
    of a ramp lags by a dt / (1 - a) in steady state: v_est = alpha (t - group delay).
    """
    for cutoff in (20.0, 200.0, 1000.0):
        estimator = VelocityEstimator(DT, cutoff)
        b, a = _filter_coefficients(DT, cutoff)
        # scipy's group delay is in samples; the differentiator's is measured at low frequency.
        _, delay = signal.group_delay((b, a), w=[1e-4])
        assert estimator.group_delay_s == pytest.approx(delay[0] * DT, rel=1e-6)
        alpha = 3.0
        t = np.arange(3000) * DT
        estimate = _run(estimator, np.column_stack([0.5 * alpha * t**2] * 6))
        np.testing.assert_allclose(estimate[-1], alpha * (t[-1] - estimator.group_delay_s),
                                   rtol=1e-9)
    # Series of a / (1 - a) = 1/x - 1/2 + x/12 - x^3/720: the next term is 0.3 % at x = 1.26.
    x = 2 * math.pi * CUTOFF * DT
    assert VelocityEstimator(DT, CUTOFF).group_delay_s == pytest.approx(
        1 / (2 * math.pi * CUTOFF) + x * DT / 12, rel=0.01)


def test_quantisation_noise_obeys_the_derived_bounds():
    """
    On quantised positions the velocity error stays within s (1 - a) / dt; its RMS matches.

    By linearity the error is the filter applied to the reading error e (|e| <= s/2), so the
    bound is s/2 times the absolute sum of the impulse response, 2 (1 - a) / dt. A motion
    crossing ~10 steps per sample makes e nearly white and uniform, so the RMS is within
    10 % of (s / sqrt 12)((1 - a)/dt) sqrt(2 / (1 + a)) (10000 correlated samples).
    """
    step = 1e-4
    t = np.arange(10000) * DT
    truth = 0.3 * np.sin(2 * np.pi * 0.7 * t[:, None] + np.linspace(0, 2, 6)) + 0.01
    quantised = np.round(truth / step) * step
    clean = _run(VelocityEstimator(DT, CUTOFF, q0=truth[0]), truth[1:])
    noisy = _run(VelocityEstimator(DT, CUTOFF, q0=quantised[0]), quantised[1:])
    error = noisy - clean
    bound, rms = VelocityEstimator(DT, CUTOFF).quantisation_noise_bound(step)
    a = math.exp(-2 * math.pi * CUTOFF * DT)
    assert bound == pytest.approx(step * (1 - a) / DT, rel=1e-12)
    assert np.abs(error).max() <= bound * (1 + 1e-9)
    assert np.abs(error).max() > 0.5 * bound, 'the bound should be nearly reached'
    assert np.sqrt(np.mean(error**2)) == pytest.approx(rms, rel=0.1)


def test_reset_first_sample_and_determinism():
    """The first sample initialises; reset sets q and v; equal inputs give equal outputs."""
    estimator = VelocityEstimator(DT, math.inf)
    assert estimator.pole == 0.0
    np.testing.assert_array_equal(estimator.update(np.ones(6)), np.zeros(6))
    np.testing.assert_allclose(estimator.update(np.full(6, 1.002)), 2.0, rtol=1e-12)
    estimator.reset(np.zeros(6), np.full(6, 5.0))
    np.testing.assert_array_equal(estimator.velocity, np.full(6, 5.0))
    rng = np.random.default_rng(0)
    positions = np.cumsum(rng.normal(0, 1e-3, (100, 6)), axis=0)
    first = _run(VelocityEstimator(DT, CUTOFF, q0=np.zeros(6)), positions)
    second = _run(VelocityEstimator(DT, CUTOFF, q0=np.zeros(6)), positions)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize('kwargs, match', [
    ({'dt_s': 0.0, 'cutoff_hz': 10.0}, 'dt_s must be a positive'),
    ({'dt_s': 1e-3, 'cutoff_hz': -1.0}, 'cutoff_hz must be > 0'),
    ({'dt_s': 1e-3, 'cutoff_hz': 10.0, 'size': 0}, 'size must be a positive integer'),
])
def test_invalid_parameters_are_refused(kwargs, match):
    """Bad periods, cut-offs and sizes raise EstimatorError naming the value."""
    with pytest.raises(EstimatorError, match=match):
        VelocityEstimator(**kwargs)


def test_invalid_samples_are_refused():
    """A NaN or wrongly shaped sample raises and leaves the state untouched."""
    estimator = VelocityEstimator(DT, CUTOFF, q0=np.zeros(6))
    with pytest.raises(EstimatorError, match='non-finite'):
        estimator.update(np.array([0, 0, math.nan, 0, 0, 0]))
    with pytest.raises(EstimatorError, match=r'shape \(6,\)'):
        estimator.update(np.zeros(3))
    np.testing.assert_allclose(estimator.update(np.full(6, 1e-3)),
                               (1 - estimator.pole) * 1.0, rtol=1e-12)


def test_update_is_the_recurrence_bit_for_bit_for_any_array_input():
    """The compiled update is d = (q - q_prev) / dt, v = a v + (1 - a) d, in numpy's bits."""
    rng = np.random.default_rng(3)
    positions = np.cumsum(rng.normal(0, 1e-3, (200, 6)), axis=0)
    estimator = VelocityEstimator(DT, CUTOFF, q0=positions[0])
    a = estimator.pole
    v, previous = np.zeros(6), positions[0].copy()
    for k, q in enumerate(positions[1:]):
        # Lists, ints, strided and read-only views are samples like any other.
        sample = [q.tolist(), q.copy(), np.repeat(q, 2)[::2], q.copy()][k % 4]
        if k % 4 == 3:
            sample.setflags(write=False)
        got = estimator.update(sample)
        v = a * v + (1.0 - a) * ((q - previous) / DT)
        previous = q
        assert np.array_equal(got, v), k
        # The estimator keeps its own copies: changing the caller's arrays changes nothing.
        if isinstance(sample, np.ndarray) and sample.flags.writeable:
            sample[...] = 1e3
    assert np.abs(v).max() > 0.1
    integers = VelocityEstimator(DT, math.inf, q0=np.zeros(6))
    np.testing.assert_array_equal(integers.update(np.arange(6)), np.arange(6) / DT)
