"""The feed-per-block time law: feeds, stops, bounds, continuity, the end at rest."""

import numpy as np
import pytest

from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.block_feed_law import (BlockFeedTimeLaw, change_distance_m,
                                                       FeedBlock)
from sr4c_contour.core.geometry.constant_feed_law import ConstantFeedTimeLaw
from sr4c_contour.core.geometry.lemniscate import lemniscate_nurbs
from sr4c_contour.core.geometry.time_law import TimeLawError

ACCEL, JERK = 0.5, 10.0  # m/s^2, m/s^3: the paper experiment's bounds
# Feeds that rise, fall, stop (a kept corner), pass a block too short to reach its feed.
BLOCKS = (FeedBlock(0.2, 0.05), FeedBlock(0.3, 0.02), FeedBlock(0.5, 0.04, stop=True),
          FeedBlock(0.505, 0.05), FeedBlock(0.8, 0.03), FeedBlock(1.0, 0.05))
DT = 1e-4  # s: the sampling of the bound checks


@pytest.fixture(scope='module')
def arc():
    """Arc-length map of the paper's NURBS (524 mm)."""
    return ArcLengthMap(lemniscate_nurbs())


@pytest.fixture(scope='module')
def law(arc):
    """Plan the law on the blocks above."""
    return BlockFeedTimeLaw(arc, BLOCKS, ACCEL, JERK)


@pytest.fixture(scope='module')
def sampled(law):
    """(t, s, v, a, j) on a grid of DT over the whole motion and a little beyond."""
    t = np.arange(-0.01, law.duration_s + 0.01, DT)
    x = law.arc_length_sample(t)
    return t, x.s_m, x.s_dot_m_s, x.s_ddot_m_s2, x.s_dddot_m_s3


def test_the_speed_never_exceeds_the_feed_of_the_block_it_is_in(law, sampled):
    """
    Wherever s is, ds/dt <= the feed of the block holding s.

    The oracle is the blocks' own feeds looked up from s; 1e-15 m/s: rounding of the ramp's
    velocity polynomial.
    """
    _, s, v, _, _ = sampled
    ends = law.block_ends_m
    feeds = np.array([block.feed_m_s for block in BLOCKS])
    block = np.minimum(np.searchsorted(ends, s, side='left'), len(ends) - 1)
    assert np.max(v - feeds[block]) <= 1e-15
    # a block longer than its ramps reaches its feed
    assert law.cruise_speeds_m_s[0] == 0.05 and law.cruise_speeds_m_s[1] == 0.02


def test_slows_before_a_lower_feed_and_stops_at_a_stop(law):
    """At the end of a block the speed is at most the next block's feed, and 0 at a stop."""
    junction = law.junction_speeds_m_s
    assert junction[0] == 0.0 and junction[-1] == 0.0
    for i, block in enumerate(BLOCKS[:-1]):
        assert junction[i + 1] <= min(block.feed_m_s, BLOCKS[i + 1].feed_m_s)
        if block.stop:
            assert junction[i + 1] == 0.0
    # the short block (about 2.6 mm) after a stop cannot reach its 50 mm/s: from rest to it
    # takes 3.75 mm (ramp time 0.15 s at a mean 25 mm/s)
    assert law.cruise_speeds_m_s[3] < 0.05


def test_bounds_continuity_and_the_end_at_rest(law, sampled):
    """
    |a| <= A, |j| <= J; v and a continuous; the motion ends at s = L at rest.

    Continuity: between samples DT apart v changes by at most A DT and a by at most J DT (plus
    rounding); a jump would show as one larger step. The end: s(T) = L exactly, v = a = 0
    after T.
    """
    t, s, v, a, j = sampled
    assert np.max(np.abs(a)) <= ACCEL * (1 + 1e-12)
    assert np.max(np.abs(j)) <= JERK * (1 + 1e-12)
    assert np.max(np.abs(np.diff(v))) <= ACCEL * DT * (1 + 1e-9)
    assert np.max(np.abs(np.diff(a))) <= JERK * DT * (1 + 1e-9)
    assert np.all(np.diff(s) >= -1e-15)
    after = t >= law.duration_s
    assert np.all(s[after] == law.length_m)
    assert np.all(v[after] == 0.0) and np.all(a[after] == 0.0)
    assert s[0] == 0.0 and v[0] == 0.0


def test_derivatives_match_finite_differences(law):
    """
    ds/dt, d2s/dt2 are the central differences of s and ds/dt (h = 1e-5 s).

    Away from the jerk switches (where the third derivative jumps) the truncation error of a
    central difference is h^2/6 |s'''| <= 2e-10 (J = 10 m/s^3); rounding of s (1e-16 m) over
    2h adds 1e-11 m/s.
    """
    h = 1e-5
    t = np.linspace(0.05, law.duration_s - 0.05, 4001)
    x, plus, minus = (law.arc_length_sample(t + d) for d in (0.0, h, -h))
    smooth = np.abs((plus.s_dddot_m_s3 - minus.s_dddot_m_s3)) == 0.0
    np.testing.assert_allclose(((plus.s_m - minus.s_m) / (2 * h))[smooth], x.s_dot_m_s[smooth],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(((plus.s_dot_m_s - minus.s_dot_m_s) / (2 * h))[smooth],
                               x.s_ddot_m_s2[smooth], rtol=0, atol=1e-9)


def test_one_block_is_the_constant_feed_law(arc):
    """With one block the plan is the constant-feed law's: the same duration and profile."""
    one = BlockFeedTimeLaw(arc, [FeedBlock(1.0, 0.05)], ACCEL, JERK)
    reference = ConstantFeedTimeLaw(arc, 0.05, ACCEL, JERK)
    assert one.duration_s == pytest.approx(reference.duration_s, rel=1e-15)
    t = np.linspace(-0.1, reference.duration_s + 0.1, 20001)
    a, b = one.evaluate(t), reference.evaluate(t)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-14)
    np.testing.assert_allclose(a.du_dt, b.du_dt, rtol=0, atol=1e-14)


def test_one_time_and_an_array_give_the_same_bits(law):
    """A float t (the compiled one-time path) gives what the same t gives inside an array."""
    t = np.linspace(0.0, law.duration_s, 37)
    array = law.evaluate(t)
    for i, ti in enumerate(t.tolist()):
        one = law.evaluate(ti)
        assert (one.u, one.du_dt, one.d2u_dt2, one.d3u_dt3) == (
            array.u[i], array.du_dt[i], array.d2u_dt2[i], array.d3u_dt3[i])


def test_change_distance_is_the_mean_speed_times_the_ramp_time():
    """A ramp from 10 to 40 mm/s with A reached: T = dv / A + A / J, D = (v0 + v1) / 2 T."""
    ramp = 0.03 / ACCEL + ACCEL / JERK
    assert change_distance_m(0.01, 0.04, ACCEL, JERK) == pytest.approx(0.025 * ramp, rel=1e-15)
    assert change_distance_m(0.04, 0.01, ACCEL, JERK) == change_distance_m(0.01, 0.04, ACCEL,
                                                                           JERK)


@pytest.mark.parametrize(('blocks', 'message'), [
    ((), 'at least one block'),
    ((FeedBlock(0.5, 0.05),), 'the last block must end at the curve end'),
    ((FeedBlock(0.5, 0.05), FeedBlock(0.4, 0.05), FeedBlock(1.0, 0.05)),
     r'blocks\[1\].u_end = 0.4 must be finite and beyond'),
    ((FeedBlock(1.0, 0.0),), r'blocks\[0\].feed_m_s must be a positive finite number'),
])
def test_bad_blocks_are_refused(arc, blocks, message):
    """No blocks, ends that do not increase or stop short, a zero feed raise TimeLawError."""
    with pytest.raises(TimeLawError, match=message):
        BlockFeedTimeLaw(arc, blocks, ACCEL, JERK)
