"""The learned feed-forward in a loop: laps, frames, and convergence on a point mass."""

import math

import numpy as np
import pytest
from sr4c_contour.core.control.lap_feedforward import LapFeedforward
from sr4c_contour.core.control.learning import LearningGains, LoopModel

H = 1e-3
N = 1000                         # one lap of a 50 mm circle per second
RADIUS = 0.05
W = 2.0 * math.pi                # rad/s along the circle
BANDWIDTH_HZ = 20.0


def _circle(t: float) -> tuple[np.ndarray, ...]:
    """Position, velocity, acceleration on the circle in the y-z plane, and r', r'', r'''."""
    c, s = math.cos(W * t), math.sin(W * t)
    p = np.array([0.4, RADIUS * c, 0.7 + RADIUS * s])
    d1 = np.array([0.0, -RADIUS * s, RADIUS * c])
    d2 = np.array([0.0, -RADIUS * c, -RADIUS * s])
    d3 = np.array([0.0, RADIUS * s, -RADIUS * c])
    return p, d1 * W, d2 * W * W, np.vstack([d1, d2, d3])


def _run(laps: int, gain: float) -> tuple[list[float], LapFeedforward]:
    """
    Drive a point mass x'' = a_cmd + d under PD (20 Hz on every axis) plus the learned term.

    d is a world disturbance that repeats every lap (a constant push plus a 3 Hz wobble).
    Returns the RMS of the error per lap.
    """
    omega = 2.0 * math.pi * BANDWIDTH_HZ
    kp, kd = omega ** 2, 2.0 * omega
    model = LoopModel((kp, kp, kp), (kd, kd, kd))
    feedforward = LapFeedforward(LearningGains(learning_gain=gain, cutoff_hz=30.0), model, H,
                                 plane_normal=np.array([1.0, 0.0, 0.0]))
    x, v = _circle(0.0)[0].copy(), _circle(0.0)[1].copy()
    rms = []
    errors = []
    for k in range(laps * N + 5):
        t = k * H
        p, pv, pa, derivatives = _circle(t)
        e, e_dot = x - p, v - pv
        u = min((k % N) / (N - 1), 1.0) if k < laps * N else 1.0     # u restarts each lap
        learned = feedforward.before_step(k, u, derivatives)
        a_cmd = pa - kd * e_dot - kp * e + (np.zeros(3) if learned is None else learned)
        feedforward.after_step(e)
        errors.append(float(e @ e))
        if k % N == N - 1:
            rms.append(math.sqrt(np.mean(errors)))
            errors = []
        d = np.array([0.0, 0.3, -0.2]) + 0.1 * np.sin(2 * math.pi * 3.0 * t + np.array([0, 1, 2]))
        v = v + (a_cmd + d) * H
        x = x + v * H
    return rms, feedforward


def test_the_learned_term_removes_a_repeating_disturbance_lap_by_lap():
    """
    Each lap removes about half of the repeating error (gamma = 0.5), as on the linear plant.

    The loop is isotropic (the same gains on every axis), so in any frame the error obeys
    e'' + k_d e' + k_p e = d + l and the learning's model is exact up to the frame's rotation
    (2 pi rad/s against 126 rad/s of bandwidth) and the semi-implicit integration: the ratio
    of successive laps is within 0.35..0.65 and four laps leave less than a tenth.
    """
    rms, feedforward = _run(5, 0.5)
    ratios = np.array(rms[2:]) / np.array(rms[1:-1])
    assert np.all((ratios > 0.35) & (ratios < 0.65)), ratios
    assert rms[4] < 0.1 * rms[0]
    # One summary per lap followed by another, the error the learning saw is the true one.
    assert feedforward.learning.samples_per_lap == N and feedforward.laps_started == 5
    assert [s.lap for s in feedforward.summaries] == [1, 2, 3, 4]
    seen = [s.eps_rms_m for s in feedforward.summaries]
    np.testing.assert_allclose(seen, rms[:4], rtol=0.05)


def test_nothing_is_learned_with_zero_gain_and_nothing_applied_after_the_last_lap():
    """Zero gain keeps the feed-forward at zero; past the first lap's length nothing is given."""
    rms, feedforward = _run(3, 0.0)
    assert rms[2] == pytest.approx(rms[1], rel=1e-3)
    assert not feedforward.learning.learned_m_s2.any()
    # The settle samples after the last lap lie beyond a lap's length: no feed-forward.
    assert feedforward.before_step(3 * N + 10, 1.0, _circle(0.0)[3]) is None
    feedforward.reset()
    assert feedforward.learning is None and feedforward.laps_started == 0
    assert feedforward.before_step(0, 0.0, _circle(0.0)[3]) is None
