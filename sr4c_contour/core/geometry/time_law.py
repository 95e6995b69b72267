"""
Time laws u(t) along a path.

A time law maps time t in [0, T] to the path parameter u and its first three time derivatives;
outside [0, T] it holds the end value with zero derivatives. The Cartesian setpoint they produce
(chain rule) is made in one place: ``SetpointGenerator`` in
:mod:`sr4c_contour.core.experiment.closed_loop`.

The paper's law is u = t / T (:class:`LinearTimeLaw`); with clamped uniform knots the parametric
speed of the NURBS is several times larger at the ends than in the middle, so that law has speed
spikes at start and stop. The laws planned along arc length instead, on
:class:`~sr4c_contour.core.geometry.arc_length_law.ArcLengthTimeLaw`, are in their own
modules: :class:`~sr4c_contour.core.geometry.constant_feed_law.ConstantFeedTimeLaw` (a constant
feed with jerk-limited start and stop ramps) and :class:`~sr4c_contour.core.geometry.
block_feed_law.BlockFeedTimeLaw` (a feed per block: a G-code program's F words). This module
holds what every law shares: the protocol, the sample, the error and the time handling.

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
