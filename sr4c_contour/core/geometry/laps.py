"""
Laps of a closed path: one time law run again and again (``time_law.laps: N``).

Each lap is the single-lap law from rest to rest, so the arm passes the start point at rest
between laps and every lap has the same setpoint, sample for sample, when the lap period is a
whole number of control periods (:func:`lap_period_for`). That is what learning over laps needs
(:mod:`sr4c_contour.core.control.learning`), and it keeps the clamped NURBS's small tangent
kink at its start/end point (doc/paper_reading.md) from being driven through at
speed. Between the end of one lap's motion and the next lap's start (less than one control
period) the setpoint holds the start point.

This lives beside :mod:`sr4c_contour.core.geometry.time_law` rather than in it: it wraps any
:class:`~sr4c_contour.core.geometry.time_law.TimeLaw` without knowing how it is computed.
"""

import math

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.time_law import TimeLaw, TimeLawError, TimeLawSample

MAX_LAPS = 1000


def lap_period_for(lap_duration_s: float, control_period_s: float) -> float:
    """
    Return the shortest whole number of control periods that holds one lap's motion.

    :param lap_duration_s: duration of the single-lap law, s.
    :param control_period_s: control period, s.
    :return: lap period, s (``samples * control_period_s``).
    :raises TimeLawError: for non-positive durations.
    """
    if not (lap_duration_s > 0.0 and control_period_s > 0.0):
        raise TimeLawError(f'lap_duration_s and control_period_s must be positive, got '
                           f'{lap_duration_s!r} and {control_period_s!r}')
    # The rounding guard keeps an exact multiple (10.7 s at 1 ms) from gaining a period.
    samples = math.ceil(lap_duration_s / control_period_s - 1e-9)
    return samples * control_period_s


class LapTimeLaw:
    """
    ``laps`` repetitions of a single-lap time law, each ``lap_period_s`` long.

    :param lap_law: the law of one lap (from rest to rest).
    :param laps: number of laps, 1..1000.
    :param lap_period_s: time from one lap's start to the next, at least the lap law's
        duration (default: that duration).
    :param curve: the path, to check that it is closed when there is more than one lap.
    :raises TimeLawError: for a bad lap count or period, or an open path driven more than once.
    """

    def __init__(self, lap_law: TimeLaw, laps: int, lap_period_s: 'float | None' = None,
                 curve: 'ParametricCurve | None' = None) -> None:
        """Check and store the laps."""
        if isinstance(laps, bool) or not isinstance(laps, int) or not 1 <= laps <= MAX_LAPS:
            raise TimeLawError(f'laps must be an integer in 1..{MAX_LAPS}, got {laps!r}')
        duration = lap_law.duration_s
        period = duration if lap_period_s is None else lap_period_s
        if isinstance(period, bool) or not isinstance(period, (int, float)) or not (
                math.isfinite(period) and period >= duration):
            raise TimeLawError(f'lap_period_s must be a finite number >= the lap duration '
                               f'{duration!r} s, got {lap_period_s!r}')
        if laps > 1 and curve is not None and not curve.is_closed:
            raise TimeLawError(f'laps = {laps} needs a closed path (its end on its start); '
                               'this path is open: use laps = 1')
        self._law = lap_law
        self._laps = laps
        self._period_s = float(period)

    @property
    def lap_law(self) -> TimeLaw:
        """Return the law of one lap."""
        return self._law

    @property
    def laps(self) -> int:
        """Return the number of laps."""
        return self._laps

    @property
    def lap_period_s(self) -> float:
        """Return the time from one lap's start to the next, s."""
        return self._period_s

    @property
    def duration_s(self) -> float:
        """Return the time of the last lap's end: (laps - 1) lap periods + one lap, s."""
        return (self._laps - 1) * self._period_s + self._law.duration_s

    def lap_of(self, t: float) -> int:
        """
        Return the lap (0-based) that time t falls in (0 before the start, the last after).

        :param t: time, s.
        :return: lap index.
        """
        return min(max(int(math.floor(t / self._period_s)), 0), self._laps - 1)

    def evaluate(self, t: 'float | np.ndarray') -> TimeLawSample:
        """
        Evaluate the lap law at the time within the lap.

        With one lap this is the lap law itself, bit for bit (t - 0 * period is t). A float
        t keeps the lap law's float path.

        :param t: time(s) in seconds.
        :return: the sample, arrays of shape np.shape(t).
        """
        if isinstance(t, float) and math.isfinite(t):
            return self._law.evaluate(t - self.lap_of(t) * self._period_s)
        t = np.asarray(t, dtype=float)
        lap = np.clip(np.floor(t / self._period_s), 0, self._laps - 1)
        return self._law.evaluate(t - lap * self._period_s)
