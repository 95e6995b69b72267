"""
Time laws u(t) along a path.

A time law maps time t in [0, T] to the path parameter u and its first three time derivatives;
outside [0, T] it holds the end value with zero derivatives. The Cartesian setpoint they produce
(chain rule) is made in one place: ``SetpointGenerator`` in
:mod:`sr4c_contour.core.experiment.closed_loop`.

The paper's law is u = t / T (:class:`LinearTimeLaw`); with clamped uniform knots the parametric
speed of the NURBS is several times larger at the ends than in the middle, so that law has speed
spikes at start and stop. :class:`ConstantFeedTimeLaw` moves at a constant feed along arc length
instead, with jerk-limited start and stop ramps; :class:`~sr4c_contour.core.geometry.
block_feed_law.BlockFeedTimeLaw` with a feed per block (a G-code program's F words), on the same
:class:`ArcLengthTimeLaw`.

The laws are one compiled kernel each (:mod:`sr4c_contour.core.geometry.kernels`), for one t
and for arrays: a float t and the same t inside an array give the same bits. A NaN t raises
:class:`TimeLawError`; +-inf holds the end values like any t outside [0, T].
"""

from dataclasses import dataclass, field
import math
from typing import Protocol, runtime_checkable

import numpy as np

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry import kernels
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.kernels import arc_length_chain_rule, s_curve, u_of_s
from sr4c_contour.core.geometry.s_curve_plan import ramp_plan, ramp_time
from sr4c_contour.core.jit import bound_kernel

#: A curve whose parametric speed drops below this fraction of its mean is treated as having
#: stationary points, where a constant feed needs infinite du/dt.
MIN_RELATIVE_SPEED = 1e-6


class TimeLawError(GeometryError):
    """Bad time-law parameters: durations, feed, bounds, or an unsuitable curve."""


@dataclass(frozen=True)
class TimeLawSample:
    """
    u and its time derivatives, arrays of the shape of the queried t (np.float64 for one t).

    ``path_derivatives``: r, r', r'', r''' at u, (4, 3) for one t and (4, *shape, 3) for an
    array, when the law evaluated the curve there anyway (the constant-feed law's chain rule),
    so that a caller need not evaluate it again; None otherwise. It is not part of equality.
    """

    u: np.ndarray
    du_dt: np.ndarray
    d2u_dt2: np.ndarray
    d3u_dt3: np.ndarray
    path_derivatives: 'np.ndarray | None' = field(default=None, compare=False, repr=False)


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


def _times(t: 'float | np.ndarray') -> 'tuple[np.ndarray, tuple[int, ...]]':
    """
    Return times as a flat float array for the kernels, and their shape.

    :param t: time(s) in seconds.
    :return: (flat contiguous array, np.shape(t)).
    :raises TimeLawError: for a NaN time.
    """
    if isinstance(t, float):
        if t != t:
            raise TimeLawError('t must be a time in seconds, got nan')
        return np.array((t,)), ()
    array = np.asarray(t, dtype=float)
    flat = np.ascontiguousarray(array.ravel())
    if np.isnan(flat).any():
        raise TimeLawError(f't must be times in seconds, got NaN at flat index '
                           f'{int(np.flatnonzero(np.isnan(flat))[0])}')
    return flat, array.shape


def _sample(out: np.ndarray, shape: 'tuple[int, ...]',
            path: 'np.ndarray | None' = None) -> TimeLawSample:
    """
    Wrap the kernel rows u, du/dt, d2u/dt2, d3u/dt3 as a sample of the queried shape.

    :param out: (4, m) rows.
    :param shape: np.shape of the queried t.
    :param path: (4, m, 3) r and its derivatives at the u of ``out``, if the law evaluated
        them.
    :return: the sample.
    """
    if not shape:
        return TimeLawSample(out[0, 0], out[1, 0], out[2, 0], out[3, 0],
                             None if path is None else path[:, 0])
    return TimeLawSample(*(row.reshape(shape) for row in out),
                         None if path is None else path.reshape((4,) + shape + (3,)))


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

    @property
    def duration_s(self) -> float:
        """Time to traverse the path, in seconds."""
        return self._duration_s

    def evaluate(self, t: 'float | np.ndarray') -> TimeLawSample:
        """
        Evaluate u(t) and its first three time derivatives.

        :param t: time(s) in seconds, clamped to [0, T] (derivatives zero outside).
        :return: the sample, arrays of shape np.shape(t).
        :raises TimeLawError: for a NaN time.
        """
        flat, shape = _times(t)
        out = np.empty((4, flat.size))
        kernels.linear_law(flat, self._duration_s, self._u_start, self._u_end, out)
        return _sample(out, shape)


def _feed_at(t, plan, length_m, u_grid, s_grid, coefficients, tolerance_m, max_iterations,
             data, path, out, rows):
    """
    Evaluate an arc-length time law (:class:`ArcLengthTimeLaw`) at one time, in one call.

    The same kernels in the same order as the evaluation of an array of times: the arc-length
    profile (the global ``profile(t, plan, out)``: :func:`s_curve` for the constant feed, a
    phase table for the feed per block), the arc-length inverse, the curve at u (the global
    ``evaluate(data, u, max_order, out)``, the curve's point kernel) and the chain rule; both
    globals are bound per law and curve kind.

    :param t: the time, s (not NaN).
    :param plan: the profile's plan.
    :param length_m: the arc-length table's total length.
    :param u_grid: its parameter nodes.
    :param s_grid: its arc lengths at the nodes.
    :param coefficients: its cubic per interval.
    :param tolerance_m: tolerance of the inverse, m.
    :param max_iterations: iterations of the inverse.
    :param data: the curve, as ``evaluate`` takes it.
    :param path: (4, 1) written: s and its time derivatives.
    :param out: (4, 1) written: u and its time derivatives.
    :param rows: (4, 3) written: r, r', r'', r''' at u.
    :return: -1 when the u derivatives are finite, else 0 (as :func:`arc_length_chain_rule`).
    """
    times = np.empty(1)
    times[0] = t
    profile(times, plan, path)  # noqa: F821
    u_of_s(path[0], length_m, u_grid, s_grid, coefficients, tolerance_m, max_iterations,
           out[0])
    evaluate(data, out[0, 0], 3, rows)  # noqa: F821
    return arc_length_chain_rule(path, rows.reshape((4, 1, 3)), out)


def _feed_program(curve, profile) -> 'tuple | None':
    """Return (compiled one-time evaluation, curve data) for a curve with a point kernel."""
    point_kernel = getattr(curve, 'point_kernel', None)
    if point_kernel is None:
        return None
    name = '_constant_feed_at' if profile is s_curve else f'_feed_at_{profile.__name__}'
    compiled = bound_kernel(_feed_at, f'{name}_{point_kernel.__name__}', evaluate=point_kernel,
                            profile=profile)
    return compiled, curve.point_kernel_data


def check_regular(arc_length_map: ArcLengthMap, law_name: str) -> None:
    """
    Refuse a curve whose parametric speed vanishes: a feed along it needs infinite du/dt.

    :param arc_length_map: the curve's arc-length map.
    :param law_name: the law's name, for the message.
    :raises TimeLawError: when the speed drops below MIN_RELATIVE_SPEED of its mean.
    """
    if arc_length_map.min_speed <= MIN_RELATIVE_SPEED * arc_length_map.mean_speed:
        raise TimeLawError(
            f'{law_name} needs a regular curve, but its parametric speed drops to '
            f'{arc_length_map.min_speed:.3e} m per unit u (mean '
            f'{arc_length_map.mean_speed:.3e}); a rest-to-rest quintic stops at every via '
            f'point: use LinearTimeLaw for it')


class ArcLengthTimeLaw:
    """
    A time law planned along arc length: u(t) = u_of_s(s(t)), s(t) from a compiled profile.

    Subclasses plan s(t) (a profile kernel ``profile(t, plan, out)`` and its plan) and call
    :meth:`_set_profile`; this class evaluates it, inverts the arc length and applies the
    chain rule.
    """

    def _set_profile(self, arc_length_map: ArcLengthMap, profile, plan: np.ndarray,
                     duration_s: float) -> None:
        """
        Store the plan of s(t).

        :param arc_length_map: arc-length map of the curve.
        :param profile: the compiled profile kernel.
        :param plan: its plan.
        :param duration_s: the duration of the law, s.
        """
        self._arc = arc_length_map
        self._length_m = arc_length_map.length_m
        self._profile = profile
        self._plan = plan
        self._duration_s = duration_s
        self._at_time = _feed_program(arc_length_map.curve, profile)

    @property
    def duration_s(self) -> float:
        """Return the time to traverse the path, in seconds."""
        return self._duration_s

    @property
    def length_m(self) -> float:
        """Path length in metres."""
        return self._length_m

    @property
    def arc_length_map(self) -> ArcLengthMap:
        """Return the arc-length map the law was planned on."""
        return self._arc

    def arc_length_sample(self, t: 'float | np.ndarray') -> ArcLengthSample:
        """
        Evaluate s(t) and its first three time derivatives.

        :param t: time(s) in seconds; clamped to [0, T] with zero derivatives outside.
        :return: the sample, arrays of shape np.shape(t).
        """
        flat, shape = _times(t)
        out = np.empty((4, flat.size))
        self._profile(flat, self._plan, out)
        return ArcLengthSample(*(row.reshape(shape) for row in out))

    def evaluate(self, t: 'float | np.ndarray') -> TimeLawSample:
        """
        Evaluate u(t) = u_of_s(s(t)) and its time derivatives by the chain rule.

        With sigma = |r'(u)|: du/ds = 1/sigma, d2u/ds2 = -(r'.r'')/sigma^4,
        d3u/ds3 = -(|r''|^2 + r'.r''')/sigma^5 + 4 (r'.r'')^2/sigma^7.

        :param t: time(s) in seconds; clamped to [0, T] with zero derivatives outside.
        :return: the sample, arrays of shape np.shape(t).
        :raises TimeLawError: for a NaN time, or where the curve's speed vanishes or overflows
            (du/dt would not be finite).
        """
        if isinstance(t, float) and self._at_time is not None and t == t:
            # One time on a curve with a point kernel (the controller's and the trajectory
            # node's case): the same kernels as below, in one compiled call.
            at_time, data = self._at_time
            path, out, rows = np.empty((4, 1)), np.empty((4, 1)), np.empty((4, 3))
            bad = at_time(t, self._plan, *self._arc.inverse_table, data, path, out, rows)
            if bad < 0:
                return TimeLawSample(out[0, 0], out[1, 0], out[2, 0], out[3, 0], rows)
            flat = np.array((t,))
        else:
            flat, shape = _times(t)
            path = np.empty((4, flat.size))
            self._profile(flat, self._plan, path)
            out = np.empty((4, flat.size))
            self._arc.u_of_s_into(path[0], out[0])
            d = self._arc.curve.derivatives(out[0], 3)
            bad = kernels.arc_length_chain_rule(path, d, out)
        if bad >= 0:
            raise TimeLawError(
                f'the u derivatives are not finite at t = {float(flat[bad])!r} s '
                f'(u = {float(out[0, bad])!r}): the parametric speed of the curve vanishes or '
                f'overflows there')
        return _sample(out, shape, d)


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
