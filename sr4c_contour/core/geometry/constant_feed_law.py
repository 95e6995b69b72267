"""
Constant feed along arc length with jerk-limited start and stop (:class:`ConstantFeedTimeLaw`).

The default time law of a run (``time_law.type: constant_feed``); s(t) is the 7-segment
S-curve planned by :mod:`sr4c_contour.core.geometry.s_curve_plan` and evaluated by the
compiled :func:`~sr4c_contour.core.geometry.kernels.s_curve`.
"""

import math

import numpy as np

from sr4c_contour.core.geometry import kernels
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.arc_length_law import ArcLengthTimeLaw, check_regular
from sr4c_contour.core.geometry.s_curve_plan import ramp_plan, ramp_time
from sr4c_contour.core.geometry.time_law import _positive, TimeLawError


class ConstantFeedTimeLaw(ArcLengthTimeLaw):
    """
    Constant feed along arc length with jerk-limited (7-segment S-curve) start and stop.

    s(t) ramps up with jerk +-J and acceleration at most A to the peak feed v, cruises, and ramps
    down symmetrically; u(t) = u_of_s(s(t)). The bounds are on the path (tangential) acceleration
    and jerk d2s/dt2, d3s/dt3; the Cartesian acceleration also has the centripetal part
    v^2 kappa. The curve must be regular (|r'| > 0): on a rest-to-rest quintic, whose parametric
    speed vanishes at every via point, a constant feed would need infinite du/dt.
    """

    def __init__(self, arc_length_map: ArcLengthMap, feed_m_s: float, accel_max_m_s2: float,
                 jerk_max_m_s3: float, reduce_feed: bool = False) -> None:
        """
        Plan the motion.

        :param arc_length_map: arc-length map of the curve to follow (it holds the curve).
        :param feed_m_s: requested cruise speed v in m/s.
        :param accel_max_m_s2: bound A on |d2s/dt2| in m/s^2.
        :param jerk_max_m_s3: bound J on |d3s/dt3| in m/s^3.
        :param reduce_feed: when the path is too short to reach the feed with these bounds,
            lower the peak feed (see ``peak_feed_m_s``, ``feed_reduced``) instead of raising.
        :raises TimeLawError: for non-positive bounds or feed, a path too short to reach the
            feed (unless reduce_feed), or a curve with stationary points.
        """
        self._feed_m_s = _positive('feed_m_s', feed_m_s)
        self._accel_max = _positive('accel_max_m_s2', accel_max_m_s2)
        self._jerk_max = _positive('jerk_max_m_s3', jerk_max_m_s3)
        check_regular(arc_length_map, 'ConstantFeedTimeLaw')
        length_m = arc_length_map.length_m
        peak = self._feed_m_s
        needed_m = peak * ramp_time(peak, self._accel_max, self._jerk_max)
        self._feed_reduced = needed_m > length_m
        if self._feed_reduced:
            if not reduce_feed:
                raise TimeLawError(
                    f'feed {peak} m/s cannot be reached on a {length_m:.6g} m path with '
                    f'accel_max {self._accel_max} m/s^2 and jerk_max {self._jerk_max} m/s^3: '
                    f'start and stop ramps need {needed_m:.6g} m; lower the feed, raise the '
                    f'bounds or pass reduce_feed=True')
            peak = self._reachable_feed(length_m)
        self._peak_m_s = peak
        ramp, t1, t2, j, a_p, s1, v1, s2, v2 = ramp_plan(peak, self._accel_max, self._jerk_max)
        self._ramp_s = ramp
        self._peak_accel = a_p
        duration = length_m / peak + ramp
        plan = np.empty(12)
        plan[[kernels.S_DURATION, kernels.S_RAMP, kernels.S_LENGTH, kernels.S_PEAK]] = (
            duration, ramp, length_m, peak)
        plan[[kernels.S_T1, kernels.S_T2, kernels.S_JERK, kernels.S_ACCEL]] = (t1, t2, j, a_p)
        plan[[kernels.S_S1, kernels.S_V1, kernels.S_S2, kernels.S_V2]] = (s1, v1, s2, v2)
        self._set_profile(arc_length_map, kernels.s_curve, plan, duration)

    def _reachable_feed(self, length: float) -> float:
        # Largest v with v * ramp_time(v) == length (the ramps alone use the whole path).
        a, j = self._accel_max, self._jerk_max
        v = (0.5 * length * math.sqrt(j)) ** (2.0 / 3.0)
        if v < a * a / j:
            return v
        return 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * length / a))

    @property
    def feed_m_s(self) -> float:
        """Return the requested feed in m/s."""
        return self._feed_m_s

    @property
    def peak_feed_m_s(self) -> float:
        """Return the cruise speed planned, in m/s (lower than feed_m_s if feed_reduced)."""
        return self._peak_m_s

    @property
    def feed_reduced(self) -> bool:
        """Return whether the path was too short for the requested feed, so it was lowered."""
        return self._feed_reduced

    @property
    def ramp_duration_s(self) -> float:
        """Duration of the start ramp (the stop ramp is the same), in seconds."""
        return self._ramp_s

    @property
    def peak_accel_m_s2(self) -> float:
        """Largest |d2s/dt2| of the plan (accel_max_m_s2 or less), in m/s^2."""
        return self._peak_accel
