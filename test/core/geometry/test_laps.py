"""Laps of a closed path: every lap repeats the single-lap law on the control grid."""

import math

import numpy as np
import pytest
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.constant_feed_law import ConstantFeedTimeLaw
from sr4c_contour.core.geometry.laps import lap_period_for, LapTimeLaw
from sr4c_contour.core.geometry.lemniscate import lemniscate_nurbs, LemniscateSpec
from sr4c_contour.core.geometry.path_file import load_nurbs_path
from sr4c_contour.core.geometry.time_law import LinearTimeLaw, TimeLawError

H = 1e-3


@pytest.fixture(scope='module')
def lemniscate_law():
    curve = lemniscate_nurbs(LemniscateSpec(x_m=0.42, center_z_m=0.715, a_m=0.1, n_points=64))
    return curve, ConstantFeedTimeLaw(ArcLengthMap(curve), 0.05, 0.5, 10.0)


def _fields(sample):
    return [np.asarray(x) for x in (sample.u, sample.du_dt, sample.d2u_dt2, sample.d3u_dt3)]


def test_one_lap_is_the_lap_law_bit_for_bit(lemniscate_law):
    """One lap changes nothing, on floats (the fast path) and on arrays."""
    curve, law = lemniscate_law
    laps = LapTimeLaw(law, 1, curve=curve)
    assert laps.duration_s == law.duration_s
    times = np.concatenate([np.linspace(-0.5, law.duration_s + 0.5, 997), [0.0, law.duration_s]])
    for got, want in zip(_fields(laps.evaluate(times)), _fields(law.evaluate(times))):
        np.testing.assert_array_equal(got, want)
    for t in times[::37].tolist():
        for got, want in zip(_fields(laps.evaluate(t)), _fields(law.evaluate(t))):
            np.testing.assert_array_equal(got, want)


def test_every_lap_repeats_the_first_on_the_control_grid(lemniscate_law):
    """
    Step i of lap j (k = j n + i, t_k = k H as the loop computes it) gives lap 0's step i.

    t_k - j P differs from i H by rounding only (a few ulp of t, < 1e-14 s), and u(t) and its
    first two derivatives are continuous with bounded rates, so they agree to 1e-13 (relative
    to their largest value).
    """
    curve, law = lemniscate_law
    period = lap_period_for(law.duration_s, H)
    n = int(round(period / H))
    laps = LapTimeLaw(law, 3, period, curve=curve)
    assert laps.duration_s == pytest.approx(2 * period + law.duration_s, rel=1e-15)
    first = _fields(laps.evaluate(np.arange(n) * H))
    for j in (1, 2):
        k = j * n + np.arange(n)
        fields = _fields(laps.evaluate(k * H))
        for got, want in zip(fields[:3], first[:3]):
            np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-13 * max(1.0, np.abs(
                want).max()))
        # The jerk steps at the S-curve's phase switches: where a switch falls on a grid
        # point, rounding may put the two laps' samples on its two sides (not used by the
        # setpoint, which needs u, u' and u'' only). Six switches per ramp, two ramps.
        jumps = ~np.isclose(fields[3], first[3], rtol=0.0, atol=1e-9 * np.abs(first[3]).max())
        assert np.count_nonzero(jumps) <= 12
        assert laps.lap_of(float(k[0] * H)) == j and laps.lap_of(float(k[-1] * H)) == j
    # The lap-to-lap joint is at rest (zero u rate), and inside a lap the law moves.
    assert float(laps.evaluate(period * 1.0).du_dt) == 0.0
    assert float(laps.evaluate(period + 0.5).du_dt) > 0.0


def test_a_dwell_between_laps_holds_the_end_point(lemniscate_law):
    """With a lap period longer than the motion, the setpoint rests at u_end in between."""
    curve, law = lemniscate_law
    laps = LapTimeLaw(law, 2, law.duration_s + 0.2, curve=curve)
    gap = law.duration_s + np.linspace(0.001, 0.199, 50)
    sample = laps.evaluate(gap)
    assert np.all(sample.u == curve.u_end) and not np.any(sample.du_dt)
    np.testing.assert_array_equal(laps.evaluate(gap + 0.0).u, law.evaluate(gap).u)
    assert float(laps.evaluate(law.duration_s + 0.2 + 0.5).u) == float(law.evaluate(0.5).u)


def test_the_lap_period_is_a_whole_number_of_control_periods():
    """lap_period_for rounds up to whole periods, and does not add one to an exact multiple."""
    assert lap_period_for(10.7, 1e-3) == pytest.approx(10.7, abs=1e-12)
    assert round(lap_period_for(10.7, 1e-3) / 1e-3) == 10700
    assert lap_period_for(10.7004, 1e-3) == pytest.approx(10.701, abs=1e-12)
    assert lap_period_for(0.25, 0.1) == pytest.approx(0.3, abs=1e-12)


def test_bad_laps_are_refused(lemniscate_law):
    """Lap count, lap period, and an open path driven more than once are named errors."""
    curve, law = lemniscate_law
    for bad in (0, 1001, 2.0, True):
        with pytest.raises(TimeLawError, match='laps must be an integer'):
            LapTimeLaw(law, bad)
    with pytest.raises(TimeLawError, match='lap_period_s'):
        LapTimeLaw(law, 2, law.duration_s - 0.1)
    with pytest.raises(TimeLawError, match='lap_period_s'):
        LapTimeLaw(law, 2, math.inf)
    open_arc = load_nurbs_path({'type': 'nurbs', 'units': 'm', 'degree': 2,
                                'knots': 'clamped_uniform',
                                'control_points': [[0.4, 0.0, 0.7], [0.4, 0.05, 0.75],
                                                   [0.4, 0.1, 0.7]]})
    with pytest.raises(TimeLawError, match='closed path'):
        LapTimeLaw(LinearTimeLaw(2.0), 2, curve=open_arc)
    assert LapTimeLaw(LinearTimeLaw(2.0), 1, curve=open_arc).laps == 1
