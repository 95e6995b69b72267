"""
The jerk-limited change of speed of the arc-length time laws: its duration and its phases.

A change of speed by v from rest (or, shifted, from any speed) with jerk +-J and acceleration
at most A: jerk +J until t1, constant acceleration A' = J t1 until t2, jerk -J until the
ramp's end. The compiled profiles evaluate it with the kernel ``s_ramp``
(:mod:`sr4c_contour.core.geometry.kernels`); the constant-feed law
(:class:`~sr4c_contour.core.geometry.constant_feed_law.ConstantFeedTimeLaw`) and the feed per block
(:class:`~sr4c_contour.core.geometry.block_feed_law.BlockFeedTimeLaw`) plan it here.
"""

import math


def ramp_time(peak_m_s: float, accel_max_m_s2: float, jerk_max_m_s3: float) -> float:
    """
    Return the duration of a jerk-limited change of speed by peak_m_s (from rest to it).

    :param peak_m_s: the change of speed, m/s (>= 0).
    :param accel_max_m_s2: bound A on the acceleration.
    :param jerk_max_m_s3: bound J on the jerk.
    :return: v / A + A / J when A is reached (v >= A^2 / J), else 2 sqrt(v / J), s.
    """
    a, j = accel_max_m_s2, jerk_max_m_s3
    if peak_m_s >= a * a / j:
        return peak_m_s / a + a / j
    return 2.0 * math.sqrt(peak_m_s / j)


def ramp_plan(peak_m_s: float, accel_max_m_s2: float, jerk_max_m_s3: float) -> tuple:
    """
    Return a jerk-limited ramp from rest to peak_m_s, as the kernel ``s_ramp`` takes it.

    :param peak_m_s: the change of speed, m/s (> 0).
    :param accel_max_m_s2: bound A on the acceleration.
    :param jerk_max_m_s3: bound J on the jerk.
    :return: (ramp duration, t1, t2, J, reached acceleration J t1, s1, v1, s2, v2).
    """
    j = jerk_max_m_s3
    ramp = ramp_time(peak_m_s, accel_max_m_s2, jerk_max_m_s3)
    t1 = min(accel_max_m_s2 / j, math.sqrt(peak_m_s / j))
    a_p = j * t1
    t_accel = max(0.0, ramp - 2.0 * t1)
    v1, s1 = 0.5 * j * t1 ** 2, j * t1 ** 3 / 6.0
    v2 = v1 + a_p * t_accel
    s2 = s1 + v1 * t_accel + 0.5 * a_p * t_accel ** 2
    return ramp, t1, t1 + t_accel, j, a_p, s1, v1, s2, v2
