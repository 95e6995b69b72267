"""
A feed per block along arc length: a G-code program's F words as one jerk-limited time law.

The path is cut into blocks (:class:`FeedBlock`: where the block ends in u, its feed, whether
the motion stops at its end, as at a corner kept sharp). The plan:

1. junction speeds: at rest at the start, the end and every stop; elsewhere at most the lower
   of the two blocks' feeds; then a forward pass (a block must be long enough to speed up from
   its entry to its exit speed) and a backward pass (long enough to slow down): the classic
   look-ahead of a CNC's feed planner;
2. per block the highest cruise speed not above its feed that still fits: speed up from the
   entry speed, cruise, slow down to the exit speed (a bisection, the distance needed growing
   with the cruise speed);
3. every change of speed is a jerk-limited ramp (jerk J, acceleration at most A), the S-curve
   kernel of the constant-feed law (:func:`~sr4c_contour.core.geometry.kernels.s_ramp`) run
   from the current speed, up or down.

So the speed never exceeds the feed of the block it is in, slows down *before* a block of lower
feed and speeds up only inside the faster block; velocity and acceleration are continuous,
|d2s/dt2| <= A and |d3s/dt3| <= J, and the motion ends at rest. With one block it is the
constant-feed law's plan. Evaluation is the shared arc-length machinery of
:class:`~sr4c_contour.core.geometry.arc_length_law.ArcLengthTimeLaw` with the phase table's kernel
(:func:`~sr4c_contour.core.geometry.kernels.block_feed_profile`).
"""

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from sr4c_contour.core.geometry import kernels
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.arc_length_law import ArcLengthTimeLaw, check_regular
from sr4c_contour.core.geometry.s_curve_plan import ramp_plan, ramp_time
from sr4c_contour.core.geometry.time_law import _positive, TimeLawError

_BISECTIONS = 80


@dataclass(frozen=True)
class FeedBlock:
    """
    One block of a path: it ends at parameter ``u_end``, runs at most at ``feed_m_s``.

    :param u_end: the path parameter where the block ends (the last block: the curve's end).
    :param feed_m_s: the block's feed, m/s (> 0).
    :param stop: come to rest at the block's end (a corner kept sharp).
    """

    u_end: float
    feed_m_s: float
    stop: bool = False


def change_distance_m(v_from: float, v_to: float, accel_max: float, jerk_max: float) -> float:
    """
    Return the arc length a jerk-limited change of speed needs.

    The ramp's velocity is point-symmetric about its middle, so the distance is the mean of the
    two speeds times the ramp's duration.

    :param v_from: speed at the start, m/s.
    :param v_to: speed at the end, m/s.
    :param accel_max: bound A, m/s^2.
    :param jerk_max: bound J, m/s^3.
    :return: distance, m.
    """
    return 0.5 * (v_from + v_to) * ramp_time(abs(v_to - v_from), accel_max, jerk_max)


def _reachable(v_from: float, cap: float, length: float, accel_max: float,
               jerk_max: float) -> float:
    """
    Return the highest speed up to cap that a block of this length reaches from v_from.

    :param v_from: speed at one end of the block, m/s.
    :param cap: the highest speed wanted at its other end, m/s.
    :param length: the block's length, m.
    :param accel_max: bound A, m/s^2.
    :param jerk_max: bound J, m/s^3.
    :return: cap when it is not above v_from or is reachable, else the reachable speed, m/s.
    """
    if cap <= v_from or change_distance_m(v_from, cap, accel_max, jerk_max) <= length:
        return cap
    low, high = v_from, cap
    for _ in range(_BISECTIONS):
        middle = 0.5 * (low + high)
        if change_distance_m(v_from, middle, accel_max, jerk_max) <= length:
            low = middle
        else:
            high = middle
    return low


def plan_speeds(lengths_m: np.ndarray, feeds_m_s: np.ndarray, stops: np.ndarray,
                accel_max: float, jerk_max: float) -> 'tuple[np.ndarray, np.ndarray]':
    """
    Return the junction speeds and the cruise speed of every block.

    :param lengths_m: (B,) block lengths, m.
    :param feeds_m_s: (B,) block feeds, m/s.
    :param stops: (B,) whether the motion stops at each block's end.
    :param accel_max: bound A, m/s^2.
    :param jerk_max: bound J, m/s^3.
    :return: (junction speeds (B + 1,), cruise speeds (B,)), m/s.
    """
    count = len(lengths_m)
    junction = np.zeros(count + 1)
    for i in range(1, count):
        junction[i] = 0.0 if stops[i - 1] else min(feeds_m_s[i - 1], feeds_m_s[i])
    for i in range(count):
        junction[i + 1] = min(junction[i + 1], _reachable(junction[i], junction[i + 1],
                                                          lengths_m[i], accel_max, jerk_max))
    for i in range(count - 1, -1, -1):
        junction[i] = min(junction[i], _reachable(junction[i + 1], junction[i], lengths_m[i],
                                                  accel_max, jerk_max))
    cruise = np.empty(count)
    for i in range(count):
        v_in, v_out = junction[i], junction[i + 1]

        def needed(v: float) -> float:
            return (change_distance_m(v_in, v, accel_max, jerk_max)
                    + change_distance_m(v, v_out, accel_max, jerk_max))
        low, high = max(v_in, v_out), feeds_m_s[i]
        if needed(high) <= lengths_m[i]:
            cruise[i] = high
            continue
        for _ in range(_BISECTIONS):
            middle = 0.5 * (low + high)
            if needed(middle) <= lengths_m[i]:
                low = middle
            else:
                high = middle
        cruise[i] = low
    return junction, cruise


def _change_row(t0: float, s0: float, v_from: float, v_to: float, accel_max: float,
                jerk_max: float) -> 'tuple[list[float], float]':
    """Return a phase row of a change of speed and its duration."""
    duration, t1, t2, j, a_p, s1, v1, s2, v2 = ramp_plan(abs(v_to - v_from), accel_max,
                                                         jerk_max)
    sign = 1.0 if v_to > v_from else -1.0
    return [t0, s0, v_from, sign, t1, t2, j, a_p, s1, v1, s2, v2], duration


def phase_table(s_ends_m: np.ndarray, junction: np.ndarray, cruise: np.ndarray,
                accel_max: float, jerk_max: float) -> np.ndarray:
    """
    Return the phases (cruises and changes of speed) of the plan, as the kernel takes them.

    :param s_ends_m: (B,) arc length at each block's end, m.
    :param junction: (B + 1,) junction speeds, m/s.
    :param cruise: (B,) cruise speeds, m/s.
    :param accel_max: bound A, m/s^2.
    :param jerk_max: bound J, m/s^3.
    :return: (P + 1, 12) rows, the last one (duration, length, 0, ...).
    """
    rows, t = [], 0.0
    for i, s_end in enumerate(s_ends_m):
        s_start = s_ends_m[i - 1] if i else 0.0
        v_in, v_top, v_out = junction[i], cruise[i], junction[i + 1]
        up = change_distance_m(v_in, v_top, accel_max, jerk_max) if v_top > v_in else 0.0
        down = change_distance_m(v_top, v_out, accel_max, jerk_max) if v_top > v_out else 0.0
        if v_top > v_in:
            row, duration = _change_row(t, s_start, v_in, v_top, accel_max, jerk_max)
            rows.append(row)
            t += duration
        cruise_m = (s_end - s_start) - up - down
        if cruise_m > 0.0:
            rows.append([t, s_start + up, v_top] + [0.0] * 9)
            t += cruise_m / v_top
        if v_top > v_out:
            row, duration = _change_row(t, s_end - down, v_top, v_out, accel_max, jerk_max)
            rows.append(row)
            t += duration
    rows.append([t, float(s_ends_m[-1])] + [0.0] * 10)
    return np.array(rows)


class BlockFeedTimeLaw(ArcLengthTimeLaw):
    """A time law with a feed per block along arc length (see the module docstring)."""

    def __init__(self, arc_length_map: ArcLengthMap, blocks: Sequence[FeedBlock],
                 accel_max_m_s2: float, jerk_max_m_s3: float) -> None:
        """
        Plan the motion.

        :param arc_length_map: arc-length map of the curve to follow.
        :param blocks: the blocks in order; the last ends at the curve's end.
        :param accel_max_m_s2: bound A on |d2s/dt2|.
        :param jerk_max_m_s3: bound J on |d3s/dt3|.
        :raises TimeLawError: for no blocks, block ends that do not increase or do not end at
            the curve's end, a non-positive feed or bound, or a curve with stationary points.
        """
        accel = _positive('accel_max_m_s2', accel_max_m_s2)
        jerk = _positive('jerk_max_m_s3', jerk_max_m_s3)
        check_regular(arc_length_map, 'BlockFeedTimeLaw')
        blocks = tuple(blocks)
        if not blocks:
            raise TimeLawError('BlockFeedTimeLaw needs at least one block')
        curve = arc_length_map.curve
        u_ends = np.array([block.u_end for block in blocks], dtype=float)
        previous = curve.u_start
        for i, block in enumerate(blocks):
            _positive(f'blocks[{i}].feed_m_s', block.feed_m_s)
            if not (math.isfinite(block.u_end) and block.u_end > previous):
                raise TimeLawError(f'blocks[{i}].u_end = {block.u_end!r} must be finite and '
                                   f'beyond the previous block end {previous!r}')
            previous = block.u_end
        if u_ends[-1] != curve.u_end:
            raise TimeLawError(f'the last block must end at the curve end u = {curve.u_end!r}, '
                               f'got {u_ends[-1]!r}')
        s_ends = np.asarray(arc_length_map.s_of_u(u_ends), dtype=float)
        s_ends[-1] = arc_length_map.length_m
        lengths = np.diff(np.concatenate(([0.0], s_ends)))
        feeds = np.array([block.feed_m_s for block in blocks])
        stops = np.array([block.stop for block in blocks])
        junction, cruise = plan_speeds(lengths, feeds, stops, accel, jerk)
        phases = phase_table(s_ends, junction, cruise, accel, jerk)
        self._blocks = blocks
        self._accel_max, self._jerk_max = accel, jerk
        self._s_ends = s_ends
        self._junction, self._cruise = junction, cruise
        self._set_profile(arc_length_map, kernels.block_feed_profile, phases,
                          float(phases[-1, kernels.P_T0]))

    @property
    def blocks(self) -> 'tuple[FeedBlock, ...]':
        """Return the blocks the law was planned for."""
        return self._blocks

    @property
    def block_ends_m(self) -> np.ndarray:
        """Return the arc length at each block's end, m (a copy)."""
        return self._s_ends.copy()

    @property
    def junction_speeds_m_s(self) -> np.ndarray:
        """Return the planned speed at the start, at every block's end, m/s (a copy)."""
        return self._junction.copy()

    @property
    def cruise_speeds_m_s(self) -> np.ndarray:
        """Return the highest planned speed in each block, m/s (a copy)."""
        return self._cruise.copy()
