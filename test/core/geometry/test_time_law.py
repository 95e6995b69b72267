"""Tests of the time laws u(t) and of the setpoints they produce, against finite differences."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.constant_feed_law import ConstantFeedTimeLaw
from sr4c_contour.core.geometry.lemniscate import (
    exact_lemniscate, lemniscate_control_points, lemniscate_nurbs)
from sr4c_contour.core.geometry.quintic_paths import RestToRestQuinticPath
from sr4c_contour.core.geometry.time_law import LinearTimeLaw, TimeLaw, TimeLawError

FEED, ACCEL, JERK = 0.05, 0.5, 5.0  # m/s, m/s^2, m/s^3: accel reaches its bound (v > A^2/J)
DT = 1e-4  # s, central differences: truncation dt^2/6 |x'''| ~ 1e-8 relative here


@pytest.fixture(scope='module')
def exact_arc():
    """Arc-length map of the exact lemniscate (analytic, smooth to every order)."""
    return ArcLengthMap(exact_lemniscate())


@pytest.fixture(scope='module')
def nurbs_arc():
    """Arc-length map of the paper's NURBS."""
    return ArcLengthMap(lemniscate_nurbs())


def _switch_times(law):
    """Return the times where the S-curve jerk jumps."""
    t_jerk = law.peak_accel_m_s2 / JERK
    t_ramp, total = law.ramp_duration_s, law.duration_s
    ramp = np.array([0.0, t_jerk, t_ramp - t_jerk, t_ramp])
    return np.concatenate((ramp, total - ramp))


def _smooth_times(law, n=3001):
    """Return times in [0, T] at least 3 DT away from every jerk switch."""
    t = np.linspace(0.0, law.duration_s, n)
    return t[np.min(np.abs(t[:, None] - _switch_times(law)), axis=1) > 3.0 * DT]


def setpoint(curve, law, t):
    """
    Sample the production SetpointGenerator (chain rule) at every time t.

    :return: u (shape of t), position_m, velocity_m_s, acceleration_m_s2 (shape of t + (3,)).
    """
    generator = SetpointGenerator(curve, law)
    times = np.asarray(t, dtype=float)
    samples = [generator.sample(x) for x in times.ravel()]

    def stack(name, tail):
        return np.array([getattr(s, name) for s in samples]).reshape(times.shape + tail)
    return SimpleNamespace(u=stack('u', ()), position_m=stack('position_m', (3,)),
                           velocity_m_s=stack('velocity_m_s', (3,)),
                           acceleration_m_s2=stack('acceleration_m_s2', (3,)))


def _central(f_plus, f_minus):
    return (f_plus - f_minus) / (2.0 * DT)


# ---------------------------------------------------------------- linear law


def test_linear_law_values_and_clamping():
    """Linear law: u = t / T inside, held at the ends with zero derivatives outside."""
    law = LinearTimeLaw(4.0, u_start=0.2, u_end=1.0)
    assert isinstance(law, TimeLaw)
    sample = law.evaluate(np.array([-1.0, 0.0, 1.0, 4.0, 5.0]))
    np.testing.assert_allclose(sample.u, [0.2, 0.2, 0.4, 1.0, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(sample.du_dt, [0.0, 0.2, 0.2, 0.2, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(sample.d2u_dt2, 0.0)
    np.testing.assert_array_equal(sample.d3u_dt3, 0.0)
    assert np.shape(law.evaluate(1.0).u) == ()
    assert law.evaluate(np.zeros((2, 3))).du_dt.shape == (2, 3)


@pytest.mark.parametrize('duration', [0.0, -1.0, float('inf'), float('nan'), True])
def test_linear_law_rejects_bad_duration(duration):
    """A non-positive or non-finite duration raises TimeLawError naming it."""
    with pytest.raises(TimeLawError, match='duration_s must be a positive finite number'):
        LinearTimeLaw(duration)


def test_linear_law_on_nurbs_has_speed_spikes_at_the_ends():
    """Clamped uniform knots: with u = t / T the end speed is ~3.7x the median (PAPER-NOTES)."""
    nurbs = lemniscate_nurbs()
    law = LinearTimeLaw(10.0)
    t = np.linspace(0.0, 10.0, 20001)
    point = setpoint(nurbs, law, t)
    speed = np.linalg.norm(point.velocity_m_s, axis=-1)
    ratio_start, ratio_end = speed[0] / np.median(speed), speed[-1] / np.median(speed)
    assert 3.4 < ratio_start < 4.0 and 3.4 < ratio_end < 4.0
    # ... and at t = T the setpoint stops dead from that speed: the held end has v = 0.
    after = setpoint(nurbs, law, 10.5)
    np.testing.assert_array_equal(after.velocity_m_s, 0.0)
    np.testing.assert_allclose(after.position_m, nurbs.derivatives(1.0, 0)[0], atol=1e-15)


def test_linear_law_setpoint_matches_finite_differences():
    """Setpoint velocity and acceleration on the exact lemniscate against central differences."""
    curve = exact_lemniscate()
    law = LinearTimeLaw(8.0)
    t = np.linspace(0.01, 7.99, 401)
    p0, pp, pm = (setpoint(curve, law, x) for x in (t, t + DT, t - DT))
    for fd, exact in ((_central(pp.position_m, pm.position_m), p0.velocity_m_s),
                      (_central(pp.velocity_m_s, pm.velocity_m_s), p0.acceleration_m_s2)):
        np.testing.assert_allclose(fd, exact, rtol=0.0, atol=1e-6 * np.max(np.abs(exact)))


# ---------------------------------------------------------------- constant feed


def test_constant_feed_timing(exact_arc):
    """T = L / v + ramp, ramp = v / A + A / J when A is reached; s(T) = L, u(T) = 1."""
    law = ConstantFeedTimeLaw(exact_arc, FEED, ACCEL, JERK)
    assert isinstance(law, TimeLaw)
    assert law.ramp_duration_s == pytest.approx(FEED / ACCEL + ACCEL / JERK, rel=1e-14)
    assert law.duration_s == pytest.approx(exact_arc.length_m / FEED + law.ramp_duration_s,
                                           rel=1e-14)
    assert law.peak_accel_m_s2 == ACCEL and not law.feed_reduced
    end = law.evaluate(law.duration_s)
    assert end.u == pytest.approx(1.0, abs=1e-12) and end.du_dt == 0.0
    path = law.arc_length_sample(np.array([0.0, law.duration_s]))
    np.testing.assert_allclose(path.s_m, [0.0, exact_arc.length_m], rtol=0, atol=1e-15)
    # A slower feed does not reach A: the ramp is 2 sqrt(v / J), peak accel sqrt(v J).
    slow = ConstantFeedTimeLaw(exact_arc, 0.02, ACCEL, JERK)
    assert slow.ramp_duration_s == pytest.approx(2.0 * math.sqrt(0.02 / JERK), rel=1e-14)
    assert slow.peak_accel_m_s2 == pytest.approx(math.sqrt(0.02 * JERK), rel=1e-14)


@pytest.mark.parametrize('feed', [FEED, 0.02])
def test_constant_feed_speed_and_bounds(exact_arc, feed):
    """|v| = feed in the cruise; d2s/dt2 and d3s/dt3 (finite differences) within the bounds."""
    curve = exact_arc.curve
    law = ConstantFeedTimeLaw(exact_arc, feed, ACCEL, JERK)
    t_ramp = law.ramp_duration_s
    cruise = np.linspace(t_ramp, law.duration_s - t_ramp, 2001)
    speed = np.linalg.norm(setpoint(curve, law, cruise).velocity_m_s, axis=-1)
    # The chain rule makes |r'| du/dt = s_dot exactly; only rounding is left.
    np.testing.assert_allclose(speed, feed, rtol=1e-6)
    # Arc length actually travelled, recomputed from u(t) through s_of_u.
    dt = 1e-3
    t = np.arange(0.0, law.duration_s + dt, dt)
    s = exact_arc.s_of_u(law.evaluate(t).u)
    accel = np.diff(s, 2) / dt ** 2
    jerk = np.diff(s, 3) / dt ** 3
    # Differences average s'' and s''' over the stencil, so they obey the same bounds; s has
    # ~1e-13 m of inverse error, i.e. 4e-7 m/s^2 and 1e-3 m/s^3 at this dt.
    assert np.max(np.abs(accel)) <= law.peak_accel_m_s2 * (1.0 + 1e-4) + 1e-6
    assert np.max(np.abs(jerk)) <= JERK * (1.0 + 1e-4) + 2e-3
    # The bounds are used, not just respected (else this test could not fail).
    assert np.max(np.abs(accel)) > 0.98 * law.peak_accel_m_s2
    assert np.max(np.abs(jerk)) > 0.9 * JERK


def test_constant_feed_u_derivatives_match_finite_differences(exact_arc):
    """du/dt, d2u/dt2, d3u/dt3 by the chain rule against central differences in time."""
    law = ConstantFeedTimeLaw(exact_arc, FEED, ACCEL, JERK)
    t = _smooth_times(law)
    s0, sp, sm = (law.evaluate(x) for x in (t, t + DT, t - DT))
    for fd, exact in ((_central(sp.u, sm.u), s0.du_dt),
                      (_central(sp.du_dt, sm.du_dt), s0.d2u_dt2),
                      (_central(sp.d2u_dt2, sm.d2u_dt2), s0.d3u_dt3)):
        # Measured errors are 1e-8 .. 1e-7 of the scale: truncation dt^2/6 |x'''|.
        np.testing.assert_allclose(fd, exact, rtol=0.0, atol=1e-6 * np.max(np.abs(exact)))


def test_constant_feed_setpoint_matches_finite_differences(exact_arc, nurbs_arc):
    """Setpoint v and a against central differences, on the exact curve and the NURBS."""
    for arc, rel in ((exact_arc, 1e-6), (nurbs_arc, 1e-4)):
        # The NURBS is only C2 (r''' jumps at the knots), so its a carries kinks and the
        # central difference of v errs by up to ~DT |jump of a'| there: looser tolerance.
        law = ConstantFeedTimeLaw(arc, FEED, ACCEL, JERK)
        t = _smooth_times(law)
        p0, pp, pm = (setpoint(arc.curve, law, x) for x in (t, t + DT, t - DT))
        pairs = [(_central(pp.position_m, pm.position_m), p0.velocity_m_s),
                 (_central(pp.velocity_m_s, pm.velocity_m_s), p0.acceleration_m_s2)]
        for fd, exact in pairs:
            np.testing.assert_allclose(fd, exact, rtol=0.0, atol=rel * np.max(np.abs(exact)))


def test_constant_feed_on_nurbs_has_no_end_spikes(nurbs_arc):
    """Unlike u = t / T, the constant feed never exceeds the feed, also at the clamped ends."""
    law = ConstantFeedTimeLaw(nurbs_arc, FEED, ACCEL, JERK)
    t = np.linspace(0.0, law.duration_s, 20001)
    speed = np.linalg.norm(setpoint(nurbs_arc.curve, law, t).velocity_m_s, axis=-1)
    assert np.max(speed) <= FEED * (1.0 + 1e-9)
    assert speed[0] == 0.0 and speed[-1] == 0.0


def test_setpoint_shapes_and_hold(exact_arc):
    """Setpoints hold the ends with zero derivatives outside [0, T]."""
    law = ConstantFeedTimeLaw(exact_arc, FEED, ACCEL, JERK)
    generator = SetpointGenerator(exact_arc.curve, law)
    assert generator.sample(1.0).velocity_m_s.shape == (3,)
    for t, u in ((-1.0, 0.0), (law.duration_s + 1.0, 1.0)):
        held = generator.sample(t)
        assert held.u == pytest.approx(u, abs=1e-12)
        for vector in (held.velocity_m_s, held.acceleration_m_s2):
            np.testing.assert_array_equal(vector, 0.0)


def test_short_path_raises_or_reduces_the_feed(exact_arc):
    """A feed the ramps cannot reach raises; with reduce_feed the peak is lowered and says so."""
    with pytest.raises(TimeLawError, match='feed 2.0 m/s cannot be reached on a 0.524412 m path'):
        ConstantFeedTimeLaw(exact_arc, 2.0, ACCEL, JERK)
    for accel in (ACCEL, 50.0):  # accel bound reached, and not reached, at the reduced peak
        law = ConstantFeedTimeLaw(exact_arc, 2.0, accel, JERK, reduce_feed=True)
        assert law.feed_reduced and law.feed_m_s == 2.0 and law.peak_feed_m_s < 2.0
        # No cruise left: the two ramps use the whole length.
        assert law.duration_s == pytest.approx(2.0 * law.ramp_duration_s, rel=1e-12)
        ramps_m = law.peak_feed_m_s * law.ramp_duration_s
        assert ramps_m == pytest.approx(exact_arc.length_m, rel=1e-12)
        mid = law.arc_length_sample(0.5 * law.duration_s)
        assert mid.s_dot_m_s == pytest.approx(law.peak_feed_m_s, rel=1e-12)
        assert mid.s_m == pytest.approx(0.5 * exact_arc.length_m, rel=1e-12)
        assert law.peak_accel_m_s2 <= accel


@pytest.mark.parametrize('feed, accel, jerk, match', [
    (0.0, ACCEL, JERK, 'feed_m_s must be a positive finite number, got 0.0'),
    (FEED, -1.0, JERK, 'accel_max_m_s2 must be a positive finite number, got -1.0'),
    (FEED, ACCEL, float('inf'), 'jerk_max_m_s3 must be a positive finite number, got inf'),
])
def test_constant_feed_rejects_bad_bounds(exact_arc, feed, accel, jerk, match):
    """Non-positive or non-finite feed and bounds raise TimeLawError naming them."""
    with pytest.raises(TimeLawError, match=match):
        ConstantFeedTimeLaw(exact_arc, feed, accel, jerk)


def test_float_and_array_times_give_the_same_bits(exact_arc, nurbs_arc):
    """
    One kernel per law: a float t and the same t in an array agree bit for bit.

    A float t of the constant-feed law on a curve with a point kernel runs as one compiled
    call; the curve derivatives it hands on are those of the curve's own evaluation at its u.
    """
    laws = [LinearTimeLaw(3.0), LinearTimeLaw(0.25, u_start=0.9, u_end=-0.3),
            ConstantFeedTimeLaw(nurbs_arc, FEED, ACCEL, JERK),
            ConstantFeedTimeLaw(exact_arc, 2.0, 0.5, 5.0, reduce_feed=True)]
    for law in laws:
        edges = (_switch_times(law) if isinstance(law, ConstantFeedTimeLaw)
                 else [0.0, law.duration_s])
        t = np.concatenate((np.linspace(-0.2, law.duration_s + 0.2, 301), edges,
                            [-0.0, math.inf, -math.inf]))
        vector = law.evaluate(t)
        for name in ('u', 'du_dt', 'd2u_dt2', 'd3u_dt3'):
            scalar = np.array([float(getattr(law.evaluate(float(x)), name)) for x in t])
            np.testing.assert_array_equal(scalar.view(np.int64),
                                          getattr(vector, name).view(np.int64), err_msg=name)
        if isinstance(law, ConstantFeedTimeLaw):
            for x in t:
                sample = law.evaluate(float(x))
                curve = law.arc_length_map.curve.derivatives(np.array([sample.u]), 3)[:, 0]
                np.testing.assert_array_equal(sample.path_derivatives.view(np.int64),
                                              curve.view(np.int64))
            # An array hands on its evaluation too: the curve at each u, of the array's shape.
            curve = law.arc_length_map.curve.derivatives(vector.u, 3)
            assert vector.path_derivatives.shape == (4, len(t), 3)
            np.testing.assert_array_equal(vector.path_derivatives.view(np.int64),
                                          curve.view(np.int64))
            grid = law.evaluate(t[:300].reshape(20, 15))
            assert grid.path_derivatives.shape == (4, 20, 15, 3)
            np.testing.assert_array_equal(grid.path_derivatives[:, 3, 7],
                                          vector.path_derivatives[:, 3 * 15 + 7])
        else:
            assert vector.path_derivatives is None


def test_nan_time_raises(exact_arc):
    """A NaN time is refused by both laws, as a float and inside an array."""
    for law in (LinearTimeLaw(1.0), ConstantFeedTimeLaw(exact_arc, FEED, ACCEL, JERK)):
        with pytest.raises(TimeLawError, match='t must be a time in seconds, got nan'):
            law.evaluate(math.nan)
        with pytest.raises(TimeLawError, match='got NaN at flat index 1'):
            law.evaluate(np.array([0.1, math.nan]))


def test_constant_feed_rejects_stationary_curves():
    """A rest-to-rest quintic stops at every via point: constant feed is refused."""
    arc = ArcLengthMap(RestToRestQuinticPath(lemniscate_control_points()))
    with pytest.raises(TimeLawError, match='needs a regular curve.*use LinearTimeLaw'):
        ConstantFeedTimeLaw(arc, FEED, ACCEL, JERK)
