"""Lap-to-lap learning: convergence on a known linear plant against the analytic factor."""

import math

import numpy as np
import pytest
from scipy import signal
from sr4c_contour.core.control.lap_learning import LapLearning
from sr4c_contour.core.control.learning import (
    convergence_factor, learning_update, LearningError, LearningGains, LoopModel, q_filter)

H = 1e-3            # control period, s
N = 1000            # samples per lap: a 1 s lap
MODEL = LoopModel.from_bandwidths(20.0, 10.0, 1.0)


def _discrete_plant(kp: float, kd: float) -> tuple[np.ndarray, np.ndarray]:
    """Return e'' + kd e' + kp e = x under a zero-order hold at H, as b(z) / a(z)."""
    b, a, _ = signal.cont2discrete(([1.0], [1.0, kd, kp]), H, method='zoh')
    return np.ravel(b), np.ravel(a)


def _periodic_response(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """
    Steady periodic response of b/a to the lap-periodic input x (one lap, axis 0).

    The lap is repeated five times and the last is kept: the slowest pole of the plants here
    (|z| = exp(-zeta w H), zeta w >= 44 /s) leaves exp(-44 * 4) of the start-up transient.
    """
    repeated = np.tile(x, (5, 1))
    return signal.lfilter(b, a, repeated, axis=0)[-len(x):]


def _bin(e: np.ndarray, frequency_hz: float) -> np.ndarray:
    """Complex amplitude of each component at one frequency that fits the lap a whole time."""
    t = np.arange(len(e)) * H
    return 2.0 / len(e) * (np.exp(-2j * math.pi * frequency_hz * t) @ e)


def _laps(gains: LearningGains, plants, disturbance: np.ndarray, laps: int) -> list:
    """Run the learning on three independent plants (b, n, t); return the error of each lap."""
    learned = np.zeros_like(disturbance)
    errors = []
    for _ in range(laps):
        e = np.column_stack([_periodic_response(b, a, (disturbance + learned)[:, i:i + 1])[:, 0]
                             for i, (b, a) in enumerate(plants)])
        errors.append(e)
        learned = learning_update(learned, e, H, gains, MODEL)
    return errors


def _expected_factor(frequency_hz: float, gains: LearningGains, plants) -> np.ndarray:
    """
    Q (1 - gamma P_model^-1 P_true), written out here from scipy's responses.

    Q: the Butterworth magnitude squared (forward and backward pass); P_model^-1: the central
    differences i sin(w H) / H and (2 cos(w H) - 2) / H^2; P_true: the discrete plant.
    """
    w = 2.0 * math.pi * frequency_hz
    bq, aq = signal.butter(gains.filter_order, gains.cutoff_hz / (0.5 / H))
    q = abs(signal.freqz(bq, aq, worN=[w * H])[1][0]) ** 2
    inverse = ((2.0 * math.cos(w * H) - 2.0) / H ** 2
               + np.array(MODEL.kd_per_s) * 1j * math.sin(w * H) / H
               + np.array(MODEL.kp_per_s2))
    plant = np.array([signal.freqz(b, a, worN=[w * H])[1][0] for b, a in plants])
    return q * (1.0 - gains.learning_gain * inverse * plant)


@pytest.mark.parametrize(('frequency_hz', 'kp_scale', 'kd_scale', 'gain', 'cutoff'), [
    (2.0, 1.0, 1.0, 0.5, 20.0),     # exact model, deep in the pass band: lambda ~ 1 - gamma
    (12.0, 1.5, 0.7, 0.8, 20.0),    # wrong model near the cut-off: a complex factor
    (60.0, 1.0, 1.0, 1.0, 15.0),    # above the cut-off: Q forgets, whatever is learned
])
def test_lap_to_lap_factor_matches_the_analytic_rate(frequency_hz, kp_scale, kd_scale, gain,
                                                     cutoff):
    """
    On a linear plant the measured lap-to-lap factor is the analytic lambda.

    With a repeating sinusoidal disturbance, c_{j+1} - c_inf = lambda (c_j - c_inf) per
    component, so (c_{j+2} - c_{j+1}) / (c_{j+1} - c_j) is lambda.

    The plant is the loop's error dynamics with the true gains (kp, kd scaled from the model's),
    driven by a zero-order hold: linear and lap-periodic, so every lap's error is a pure tone at
    the disturbance frequency. The learning's circular filter differs from an exact circular
    convolution only by the wrap-padding truncation (25 time constants: below 1e-7) and its
    derivatives are exactly the central differences, so lambda matches to 1e-5.
    """
    gains = LearningGains(learning_gain=gain, cutoff_hz=cutoff)
    plants = [_discrete_plant(kp * kp_scale, kd * kd_scale)
              for kp, kd in zip(MODEL.kp_per_s2, MODEL.kd_per_s)]
    t = np.arange(N) * H
    phases = np.array([0.1, 1.2, 2.3])
    disturbance = 0.3 * np.sin(2.0 * math.pi * frequency_hz * t[:, None] + phases)
    errors = _laps(gains, plants, disturbance, 4)
    c = np.array([_bin(e, frequency_hz) for e in errors])
    measured = (c[3] - c[2]) / (c[2] - c[1])
    expected = _expected_factor(frequency_hz, gains, plants)
    np.testing.assert_allclose(measured, expected, rtol=0.0, atol=1e-5)
    # The package's own prediction is the same formula.
    w = 2.0 * math.pi * frequency_hz * H
    plant = np.array([signal.freqz(b, a, worN=[w])[1][0] for b, a in plants])
    np.testing.assert_allclose(convergence_factor(frequency_hz, H, gains, MODEL, plant),
                               expected, rtol=1e-12, atol=1e-12)
    # The error of each lap is that tone and nothing else (a linear, lap-periodic loop).
    for e, amplitude in zip(errors, c):
        np.testing.assert_allclose(
            e, np.real(amplitude * np.exp(2j * math.pi * frequency_hz * t[:, None])),
            atol=1e-6 * np.abs(c[0]).max())


def test_exact_model_removes_the_repeating_error_down_to_the_q_filter_residual():
    """
    With the exact model and gamma = 1 in the pass band, a few laps remove a multi-tone error.

    Tones at 1, 3 and 5 Hz against a 40 Hz cut-off: |lambda| ~ pi f H at each (the zero-order
    hold's half-sample lag, which the central differences do not invert; Q's droop is 2e-4
    there), at most 0.016, so after five updates what is left is the fixed point
    c_inf = P (1 - Q) D / (1 - lambda): the part of the disturbance Q does not pass.
    """
    gains = LearningGains(learning_gain=1.0, cutoff_hz=40.0)
    plants = [_discrete_plant(kp, kd) for kp, kd in zip(MODEL.kp_per_s2, MODEL.kd_per_s)]
    t = np.arange(N) * H
    disturbance = sum(0.2 / k * np.sin(2.0 * math.pi * k * t[:, None] + np.array([0.0, 0.5, 1.])
                                       * k) for k in (1, 3, 5))
    errors = _laps(gains, plants, disturbance, 6)
    bq, aq = signal.butter(gains.filter_order, gains.cutoff_hz / (0.5 / H))
    for f in (1.0, 3.0, 5.0):
        factor = _expected_factor(f, gains, plants)
        np.testing.assert_allclose(np.abs(factor), math.pi * f * H, rtol=0.05)
        w = 2.0 * math.pi * f * H
        q = abs(signal.freqz(bq, aq, worN=[w])[1][0]) ** 2
        plant = np.array([signal.freqz(b, a, worN=[w])[1][0] for b, a in plants])
        fixed_point = plant * (1.0 - q) * _bin(disturbance, f) / (1.0 - factor)
        # lambda^5 (c_0 - c_inf) is below 1e-9 c_0 ~ 1e-5 c_inf.
        np.testing.assert_allclose(_bin(errors[5], f), fixed_point, rtol=1e-4)
    rms = [float(np.sqrt(np.mean(e ** 2))) for e in errors]
    assert rms[5] < 2e-3 * rms[0]
    assert rms[1] < 0.02 * rms[0]


def test_too_large_a_gain_diverges_as_predicted():
    """A gain of 1.5 with a model twice too soft: |lambda| > 1 and the error grows lap by lap."""
    gains = LearningGains(learning_gain=1.5, cutoff_hz=20.0)
    plants = [_discrete_plant(kp / 2.0, kd) for kp, kd in zip(MODEL.kp_per_s2, MODEL.kd_per_s)]
    t = np.arange(N) * H
    disturbance = 0.3 * np.sin(2.0 * math.pi * 1.0 * t[:, None]) * np.ones(3)
    predicted = np.abs(_expected_factor(1.0, gains, plants))
    assert predicted.min() > 1.0
    errors = _laps(gains, plants, disturbance, 4)
    growth = np.abs(_bin(errors[3], 1.0)) / np.abs(_bin(errors[2], 1.0))
    # Three updates from a zero start: the ratio of successive laps tends to |lambda|.
    assert np.all(growth > 1.0)


def test_q_filter_is_zero_phase_and_circular():
    """A tone keeps its phase, is scaled by |B/A|^2, and the lap's ends join without a seam."""
    gains = LearningGains(cutoff_hz=20.0, filter_order=2)
    t = np.arange(N) * H
    magnitudes = []
    for frequency in (2.0, 20.0, 50.0):
        tone = np.sin(2.0 * math.pi * frequency * t + 0.7)[:, None]
        filtered = q_filter(tone, H, gains)
        b, a = signal.butter(2, 20.0 / 500.0)
        magnitude = abs(signal.freqz(b, a, worN=[2.0 * math.pi * frequency * H])[1][0]) ** 2
        np.testing.assert_allclose(filtered, magnitude * tone, atol=1e-7)
        magnitudes.append(magnitude)
    # butter's prewarped design has |B/A| = 1/sqrt(2) at the cut-off: the two passes halve it.
    assert magnitudes[1] == pytest.approx(0.5, rel=1e-9)
    assert magnitudes[0] > 0.999 and magnitudes[2] < 0.03


def test_lap_learning_records_updates_and_resets_on_a_new_path():
    """The stateful wrapper learns once per complete lap, skips incomplete laps, and resets."""
    gains = LearningGains(learning_gain=0.5, cutoff_hz=20.0)
    learning = LapLearning(N, H, gains, MODEL)
    assert learning.use_path('lemniscate') is True
    t = np.arange(N) * H
    eps = 1e-6 * np.column_stack([np.sin(2 * math.pi * t), np.cos(2 * math.pi * t), 0 * t])
    for i in range(N):
        assert np.all(learning.feedforward(i) == 0.0)
        learning.record(i, eps[i])
    summary = learning.finish_lap()
    expected = learning_update(np.zeros((N, 3)), eps, H, gains, MODEL)
    np.testing.assert_array_equal(learning.learned_m_s2, expected)
    np.testing.assert_array_equal(learning.feedforward(17), expected[17])
    assert summary.lap == 1 and summary.eps_rms_m == pytest.approx(1e-6, rel=1e-9)
    # A lap with a missing sample teaches nothing.
    for i in range(N - 1):
        learning.record(i, eps[i])
    assert learning.finish_lap() is None
    np.testing.assert_array_equal(learning.learned_m_s2, expected)
    assert learning.use_path('lemniscate') is False
    assert learning.use_path('helix') is True
    assert learning.laps_learned == 0 and not learning.learned_m_s2.any()
    with pytest.raises(LearningError, match='lap index 1000'):
        learning.feedforward(N)
    with pytest.raises(LearningError, match='eps_local_m'):
        learning.record(0, [math.nan, 0.0, 0.0])


def test_record_many_stores_what_record_stores_or_nothing():
    """A bulk record learns the same bits as one record per step; bad input stores nothing."""
    gains = LearningGains(learning_gain=0.5, cutoff_hz=20.0)
    eps = np.random.default_rng(7).normal(0.0, 1e-6, (N, 3))
    one_by_one, at_once = LapLearning(N, H, gains, MODEL), LapLearning(N, H, gains, MODEL)
    order = np.random.default_rng(8).permutation(N)
    for i in order:
        one_by_one.record(int(i), eps[i])
    at_once.record_many(order.tolist(), [eps[i] for i in order])
    one_by_one.finish_lap()
    at_once.finish_lap()
    np.testing.assert_array_equal(at_once.learned_m_s2, one_by_one.learned_m_s2)
    assert at_once.laps_learned == one_by_one.laps_learned == 1
    bad_rows = eps.copy()
    bad_rows[5, 1] = math.inf
    for indices, rows, match in ((range(N), bad_rows, 'finite'),
                                 ([0, N], eps[:2], 'lap indices'),
                                 ([-1, 0], eps[:2], 'lap indices'),
                                 ([0, 1], eps[:3], 'eps_local_m')):
        with pytest.raises(LearningError, match=match):
            at_once.record_many(list(indices), rows)
    assert at_once.finish_lap() is None  # nothing of the refused records was stored


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'learning_gain': -0.1}, 'learning_gain'),
    ({'learning_gain': 2.0}, 'learning_gain'),
    ({'cutoff_hz': 0.0}, 'cutoff_hz'),
    ({'filter_order': 2.5}, 'filter_order'),
    ({'filter_order': 0}, 'filter_order'),
])
def test_gains_out_of_range_are_refused(kwargs, match):
    """Each gain names itself and its range."""
    with pytest.raises(LearningError, match=match):
        LearningGains(**kwargs)


def test_cutoff_above_nyquist_is_refused():
    """A cut-off at or above half the control rate cannot be a low-pass."""
    with pytest.raises(LearningError, match='Nyquist'):
        LapLearning(N, 1e-3, LearningGains(cutoff_hz=500.0), MODEL)
