"""
Time laws planned along arc length: u(t) = u_of_s(s(t)), s(t) from a compiled profile.

:class:`ArcLengthTimeLaw` is the base of the constant-feed law
(:mod:`sr4c_contour.core.geometry.constant_feed_law`) and the feed-per-block law
(:mod:`sr4c_contour.core.geometry.block_feed_law`): a subclass plans s(t), this class evaluates
it, inverts the arc length and applies the chain rule, for one time in one compiled call
(:func:`_feed_at`, bound per profile and curve kind) and for arrays through the same kernels.
"""

from dataclasses import dataclass

import numpy as np

from sr4c_contour.core.geometry import kernels
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.kernels import arc_length_chain_rule, s_curve, u_of_s
from sr4c_contour.core.geometry.time_law import _sample, _times, TimeLawError, TimeLawSample
from sr4c_contour.core.jit import bound_kernel

#: A curve whose parametric speed drops below this fraction of its mean is treated as having
#: stationary points, where a constant feed needs infinite du/dt.
MIN_RELATIVE_SPEED = 1e-6


@dataclass(frozen=True)
class ArcLengthSample:
    """Arc length and its time derivatives (m, m/s, m/s^2, m/s^3), shape of the queried t."""

    s_m: np.ndarray
    s_dot_m_s: np.ndarray
    s_ddot_m_s2: np.ndarray
    s_dddot_m_s3: np.ndarray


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
