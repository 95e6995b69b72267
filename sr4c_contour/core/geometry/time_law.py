"""
Time laws u(t) along a path.

A time law maps time t in [0, T] to the path parameter u and its first three time derivatives;
outside [0, T] it holds the end value with zero derivatives. The Cartesian setpoint they produce
(chain rule) is made in one place: ``SetpointGenerator`` in
:mod:`sr4c_contour.core.experiment.closed_loop`.

The paper's law is u = t / T (:class:`LinearTimeLaw`); with clamped uniform knots the parametric
speed of the NURBS is several times larger at the ends than in the middle, so that law has speed
spikes at start and stop. :class:`ConstantFeedTimeLaw` moves at a constant feed along arc length
instead, with jerk-limited start and stop ramps.

A float t (Python or numpy, the control loop's case) is evaluated on Python floats: the numpy
machinery costs ~1 us per operation on 0-d arrays, which made a scalar ``evaluate`` of the
constant feed ~70 us. The float path does the same IEEE operations in the same order as the
numpy path, so it gives the same numbers bit for bit, of the same types, as that path on a 0-d
array; where numpy's result is not plain IEEE arithmetic (the power ``v ** 3`` of a 0-d array
runs numpy's own power loop), the float path calls numpy. Arrays, including 0-d ones, and
non-finite t take the numpy path. On an array of times the chain rule's powers are numpy's
array loops (``x ** 2`` a product), so a float t and the same t in an array may differ in the
last bits of the u derivatives (test/core/test_fast_paths.py).
"""

from dataclasses import dataclass
import math
from typing import Protocol, runtime_checkable

import numpy as np

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry.arc_length import ArcLengthMap

#: A curve whose parametric speed drops below this fraction of its mean is treated as having
#: stationary points, where a constant feed needs infinite du/dt.
MIN_RELATIVE_SPEED = 1e-6


class TimeLawError(GeometryError):
    """Bad time-law parameters: durations, feed, bounds, or an unsuitable curve."""


@dataclass(frozen=True)
class TimeLawSample:
    """u and its time derivatives, arrays of the shape of the queried t."""

    u: np.ndarray
    du_dt: np.ndarray
    d2u_dt2: np.ndarray
    d3u_dt3: np.ndarray


@dataclass(frozen=True)
class ArcLengthSample:
    """Arc length and its time derivatives (m, m/s, m/s^2, m/s^3), shape of the queried t."""

    s_m: np.ndarray
    s_dot_m_s: np.ndarray
    s_ddot_m_s2: np.ndarray
    s_dddot_m_s3: np.ndarray


@runtime_checkable
class TimeLaw(Protocol):
    """A map from time t in [0, duration_s] to the path parameter u and its derivatives."""

    @property
    def duration_s(self) -> float:
        """Time to traverse the path, in seconds."""

    def evaluate(self, t: 'float | np.ndarray') -> TimeLawSample:
        """
        Evaluate u(t) and its first three time derivatives.

        :param t: time(s) in seconds; outside [0, duration_s] u holds its end value and the
            derivatives are zero.
        :return: the sample, arrays of shape np.shape(t).
        """


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0.0):
        raise TimeLawError(f'{name} must be a positive finite number, got {value!r}')
    return float(value)


class LinearTimeLaw:
    """The paper's time law, u = u_start + (u_end - u_start) t / T."""

    def __init__(self, duration_s: float, u_start: float = 0.0, u_end: float = 1.0) -> None:
        """
        Build the law.

        :param duration_s: T in seconds, positive.
        :param u_start: u at t = 0.
        :param u_end: u at t = T.
        :raises TimeLawError: for a non-positive duration or non-finite u values.
        """
        self._duration_s = _positive('duration_s', duration_s)
        for name, value in (('u_start', u_start), ('u_end', u_end)):
            if not math.isfinite(value):
                raise TimeLawError(f'{name} must be finite, got {value!r}')
        self._u_start = float(u_start)
        self._u_end = float(u_end)
        self._rate = (self._u_end - self._u_start) / self._duration_s

    @property
    def duration_s(self) -> float:
        """Time to traverse the path, in seconds."""
        return self._duration_s

    def evaluate(self, t: 'float | np.ndarray') -> TimeLawSample:
        """
        Evaluate u(t) and its first three time derivatives.

        A finite float t takes the float path (see the module docstring): ~1 us instead of ~7.

        :param t: time(s) in seconds, clamped to [0, T] (derivatives zero outside).
        :return: the sample, arrays of shape np.shape(t).
        """
        if isinstance(t, float) and math.isfinite(t):
            duration = self._duration_s
            # min(max()) is np.clip here, also for -0.0; the types are those of the numpy path.
            fraction = min(max(t, 0.0), duration) / duration
            return TimeLawSample(
                np.float64(self._u_start + (self._u_end - self._u_start) * fraction),
                np.array(self._rate if 0.0 <= t <= duration else 0.0), np.array(0.0),
                np.array(0.0))
        t = np.asarray(t, dtype=float)
        inside = (t >= 0.0) & (t <= self._duration_s)
        fraction = np.clip(t, 0.0, self._duration_s) / self._duration_s
        rate = self._rate
        zeros = np.zeros_like(t)
        return TimeLawSample(self._u_start + (self._u_end - self._u_start) * fraction,
                             np.where(inside, rate, 0.0), zeros, zeros.copy())


class ConstantFeedTimeLaw:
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
        self._arc = arc_length_map
        self._length_m = arc_length_map.length_m
        if arc_length_map.min_speed <= MIN_RELATIVE_SPEED * arc_length_map.mean_speed:
            raise TimeLawError(
                f'ConstantFeedTimeLaw needs a regular curve, but its parametric speed drops to '
                f'{arc_length_map.min_speed:.3e} m per unit u (mean '
                f'{arc_length_map.mean_speed:.3e}); a rest-to-rest quintic stops at every via '
                f'point: use LinearTimeLaw for it')
        peak = self._feed_m_s
        needed_m = peak * self._ramp_time(peak)
        self._feed_reduced = needed_m > self._length_m
        if self._feed_reduced:
            if not reduce_feed:
                raise TimeLawError(
                    f'feed {peak} m/s cannot be reached on a {self._length_m:.6g} m path with '
                    f'accel_max {self._accel_max} m/s^2 and jerk_max {self._jerk_max} m/s^3: '
                    f'start and stop ramps need {needed_m:.6g} m; lower the feed, raise the '
                    f'bounds or pass reduce_feed=True')
            peak = self._reachable_feed()
        self._peak_m_s = peak
        self._ramp_s = self._ramp_time(peak)
        self._t_jerk_s = min(self._accel_max / self._jerk_max, math.sqrt(peak / self._jerk_max))
        self._peak_accel = self._jerk_max * self._t_jerk_s
        self._t_accel_s = max(0.0, self._ramp_s - 2.0 * self._t_jerk_s)
        self._duration_s = self._length_m / peak + self._ramp_s
        # Phase ends and the state at them, shared by the numpy and the float path.
        j, a_p, t1 = self._jerk_max, self._peak_accel, self._t_jerk_s
        self._t2_s = t1 + self._t_accel_s
        self._v1, self._s1 = 0.5 * j * t1 ** 2, j * t1 ** 3 / 6.0
        self._v2 = self._v1 + a_p * self._t_accel_s
        self._s2 = self._s1 + self._v1 * self._t_accel_s + 0.5 * a_p * self._t_accel_s ** 2
        # v ** 3 of the cruise as the numpy path computes it (numpy's power loop, not libm's).
        self._peak_cubed = float(np.asarray(peak) ** 3)

    def _ramp_time(self, v: float) -> float:
        a, j = self._accel_max, self._jerk_max
        if v >= a * a / j:
            return v / a + a / j
        return 2.0 * math.sqrt(v / j)

    def _reachable_feed(self) -> float:
        # Largest v with v * ramp_time(v) == length (the ramps alone use the whole path).
        a, j, length = self._accel_max, self._jerk_max, self._length_m
        v = (0.5 * length * math.sqrt(j)) ** (2.0 / 3.0)
        if v < a * a / j:
            return v
        return 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * length / a))

    @property
    def duration_s(self) -> float:
        """Total time: length / peak feed + one ramp time, in seconds."""
        return self._duration_s

    @property
    def length_m(self) -> float:
        """Path length in metres."""
        return self._length_m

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

    @property
    def arc_length_map(self) -> ArcLengthMap:
        """Return the arc-length map the law was planned on."""
        return self._arc

    def _ramp_up(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        # Phases of the start ramp: jerk +J until t1, constant accel until t2, jerk -J after.
        j, a_p = self._jerk_max, self._peak_accel
        t1, t2 = self._t_jerk_s, self._t2_s
        v1, s1, v2, s2 = self._v1, self._s1, self._v2, self._s2
        first, second = tau < t1, tau < t2
        d = np.where(first, tau, np.where(second, tau - t1, tau - t2))
        s_0 = np.where(first, 0.0, np.where(second, s1, s2))
        v_0 = np.where(first, 0.0, np.where(second, v1, v2))
        a_0 = np.where(first, 0.0, a_p)
        jerk = np.where(first, j, np.where(second, 0.0, -j))
        s = s_0 + d * (v_0 + d * (0.5 * a_0 + d * jerk / 6.0))
        v = v_0 + d * (a_0 + 0.5 * d * jerk)
        return s, v, a_0 + d * jerk, jerk

    def _float_arc_length(self, t: float) -> tuple[float, float, float, float]:
        # arc_length_sample and _ramp_up on one finite float, operation for operation.
        duration, ramp, j, a_p = self._duration_s, self._ramp_s, self._jerk_max, self._peak_accel
        tc = min(max(t, 0.0), duration)
        in_down = tc > duration - ramp
        in_up = not in_down and tc < ramp
        tau = duration - tc if in_down else min(tc, ramp)
        if tau < self._t_jerk_s:
            d, s_0, v_0, a_0, jerk = tau, 0.0, 0.0, 0.0, j
        elif tau < self._t2_s:
            d, s_0, v_0, a_0, jerk = tau - self._t_jerk_s, self._s1, self._v1, a_p, 0.0
        else:
            d, s_0, v_0, a_0, jerk = tau - self._t2_s, self._s2, self._v2, a_p, -j
        s_r = s_0 + d * (v_0 + d * (0.5 * a_0 + d * jerk / 6.0))
        if in_down:
            s, v, acc = self._length_m - s_r, v_0 + d * (a_0 + 0.5 * d * jerk), -(a_0 + d * jerk)
        elif in_up:
            s, v, acc = s_r, v_0 + d * (a_0 + 0.5 * d * jerk), a_0 + d * jerk
        else:
            s, v, acc, jerk = s_r + self._peak_m_s * (tc - ramp), self._peak_m_s, 0.0, 0.0
        if not 0.0 <= t <= duration:
            v = acc = jerk = 0.0
        return min(max(s, 0.0), self._length_m), v, acc, jerk

    def _float_evaluate(self, t: float) -> 'TimeLawSample | None':
        # evaluate on one finite float; None where float arithmetic would raise instead of
        # returning inf/NaN as numpy does (zero or overflowing speed terms).
        s, v, acc, jerk = self._float_arc_length(t)
        u = self._arc.u_of_s(s)
        _, (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = self._arc.curve.derivatives(u, 3).tolist()
        # np.sum of three terms adds them left to right; np.float64 ** n is libm's pow, as here.
        r1r1 = x1 * x1 + y1 * y1 + z1 * z1
        r1r2 = x1 * x2 + y1 * y2 + z1 * z2
        r2r2 = x2 * x2 + y2 * y2 + z2 * z2
        r1r3 = x1 * x3 + y1 * y3 + z1 * z3
        if not r1r1 > 0.0:
            return None
        try:
            sigma = math.sqrt(r1r1)
            u_s = 1.0 / sigma
            u_ss = -r1r2 / r1r1 ** 2
            u_sss = (-(r2r2 + r1r3) / (r1r1 ** 2 * sigma)
                     + 4.0 * r1r2 ** 2 / (r1r1 ** 3 * sigma))
        except (OverflowError, ZeroDivisionError):
            return None
        # The numpy path's v is a 0-d array: v ** 2 is v * v there, v ** 3 numpy's power loop.
        if v == self._peak_m_s:
            v_cubed = self._peak_cubed
        else:
            v_cubed = float(np.asarray(v) ** 3)
        return TimeLawSample(u, np.float64(v * u_s), np.float64(acc * u_s + v * v * u_ss),
                             np.float64(jerk * u_s + 3.0 * v * acc * u_ss + v_cubed * u_sss))

    def arc_length_sample(self, t: 'float | np.ndarray') -> ArcLengthSample:
        """
        Evaluate s(t) and its first three time derivatives.

        :param t: time(s) in seconds; clamped to [0, T] with zero derivatives outside.
        :return: the sample, arrays of shape np.shape(t).
        """
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self._duration_s)
        # The stop ramp is the start ramp run backwards from T: s = L - s_up(T - t).
        in_down = tc > self._duration_s - self._ramp_s
        in_up = ~in_down & (tc < self._ramp_s)
        tau = np.where(in_down, self._duration_s - tc, np.minimum(tc, self._ramp_s))
        s_r, v_r, a_r, j_r = self._ramp_up(tau)
        cruise_s = s_r + self._peak_m_s * (tc - self._ramp_s)
        s = np.where(in_down, self._length_m - s_r, np.where(in_up, s_r, cruise_s))
        v = np.where(in_down | in_up, v_r, self._peak_m_s)
        acc = np.where(in_down, -a_r, np.where(in_up, a_r, 0.0))
        jerk = np.where(in_down | in_up, j_r, 0.0)
        inside = (t >= 0.0) & (t <= self._duration_s)
        return ArcLengthSample(np.clip(s, 0.0, self._length_m), np.where(inside, v, 0.0),
                               np.where(inside, acc, 0.0), np.where(inside, jerk, 0.0))

    def evaluate(self, t: 'float | np.ndarray') -> TimeLawSample:
        """
        Evaluate u(t) = u_of_s(s(t)) and its time derivatives by the chain rule.

        With sigma = |r'(u)|: du/ds = 1/sigma, d2u/ds2 = -(r'.r'')/sigma^4,
        d3u/ds3 = -(|r''|^2 + r'.r''')/sigma^5 + 4 (r'.r'')^2/sigma^7.

        A finite float t takes the float path (see the module docstring): ~10 us instead of ~70.

        :param t: time(s) in seconds; clamped to [0, T] with zero derivatives outside.
        :return: the sample, arrays of shape np.shape(t).
        """
        if isinstance(t, float) and math.isfinite(t):
            sample = self._float_evaluate(t)
            if sample is not None:
                return sample
        path = self.arc_length_sample(t)
        u = self._arc.u_of_s(path.s_m)
        d = self._arc.curve.derivatives(u, 3)
        r1r1 = np.sum(d[1] * d[1], axis=-1)
        r1r2 = np.sum(d[1] * d[2], axis=-1)
        r2r2 = np.sum(d[2] * d[2], axis=-1)
        r1r3 = np.sum(d[1] * d[3], axis=-1)
        sigma = np.sqrt(r1r1)
        u_s = 1.0 / sigma
        u_ss = -r1r2 / r1r1 ** 2
        u_sss = -(r2r2 + r1r3) / (r1r1 ** 2 * sigma) + 4.0 * r1r2 ** 2 / (r1r1 ** 3 * sigma)
        v, acc, jerk = path.s_dot_m_s, path.s_ddot_m_s2, path.s_dddot_m_s3
        return TimeLawSample(u, v * u_s, acc * u_s + v ** 2 * u_ss,
                             jerk * u_s + 3.0 * v * acc * u_ss + v ** 3 * u_sss)
