"""
The controller's setpoint buffer: windows of setpoints published ahead, sampled at each stamp.

The trajectory node publishes setpoints ahead of time as windows of many points (like a joint
trajectory controller receives a trajectory); the controller keeps them in a
:class:`SetpointBuffer` and samples it at the stamp of each joint state. A point is the
setpoint of one instant, stored as one row of :data:`ROW_SIZE` floats in the layout of the
``setpoint`` message (positions, velocities, accelerations of tcp_x, tcp_y, tcp_z, path_u):

    [x, y, z, u,  vx, vy, vz, du/dt,  ax, ay, az, d2u/dt2]

Times are integer nanoseconds of simulation time, so a stamp on the control grid finds its
point by equality and the sample is bit for bit the one the trajectory node computed
(:func:`sr4c_contour.core.sim.step_time.stamp_time_s` gives its float time, the
offline loop's t_k). A stamp between two points (off the grid of the window) is interpolated
with the quintic Hermite polynomial through both points' position, velocity and acceleration,
as a joint trajectory controller interpolates; it is counted.

The publishing side is :class:`WindowSource`: it computes the setpoints of the steps ahead of
the current one with :meth:`SetpointGenerator.sample` at the offline loop's t_k, one step per
step of the clock in the steady state (so its CPU time is spread evenly), and hands out
windows of ``refill_steps`` consecutive points whenever that many are ready, keeping the
published points ``horizon_steps`` ahead of the clock.

Insertion follows the joint trajectory controller's rule: a window replaces every buffered
point at or after its first stamp and keeps the earlier ones. Consecutive windows that start
where the previous one ended simply append; a window that starts earlier (the clock went back,
the publisher restarted) replaces the future it overlaps. A stamp beyond the last point is a
window that ran out (:class:`WindowRanOutError`); a stamp before the first point kept is time
gone back past the buffer (:class:`BeforeWindowError`). Neither is ever answered with a held
value: the caller decides (the controller stops commanding, which brings the simulator into its
safe state).
"""

from bisect import bisect_left
from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from sr4c_contour.core.errors import ExperimentError
from sr4c_contour.core.experiment.setpoints import SetpointGenerator, SetpointSample
from sr4c_contour.core.sim.step_time import NS_PER_S, stamp_time_s, step_stamp_ns, step_time_s

ROW_SIZE = 12
"""Floats per point: 4 positions, 4 velocities, 4 accelerations (tcp_x, tcp_y, tcp_z, path_u)."""
PRUNE_AT = 4096
"""Sampled-past points kept before they are dropped in one go (amortised O(1) per sample)."""


class SetpointWindowError(ExperimentError):
    """A setpoint window or a sample of the buffer is refused."""


class WindowInputError(SetpointWindowError):
    """A window with no points, unordered stamps, a wrong shape or non-finite values."""


class OutOfWindowError(SetpointWindowError):
    """A stamp the buffer holds no setpoint for (never answered with a held value)."""


class WindowRanOutError(OutOfWindowError):
    """The stamp is after the last buffered point: the setpoint window ran out."""


class BeforeWindowError(OutOfWindowError):
    """The stamp is before the first buffered point: time went back past the buffer."""


@dataclass(frozen=True)
class BufferCounters:
    """
    What a buffer has seen.

    :param windows: windows inserted.
    :param points: points inserted.
    :param replaced: buffered points dropped because a later window started at or before them.
    :param exact: samples that found a point at their stamp.
    :param interpolated: samples between two points (quintic Hermite).
    """

    windows: int
    points: int
    replaced: int
    exact: int
    interpolated: int


def _check_window(stamps_ns: Sequence[int], rows) -> tuple[list[int], np.ndarray]:
    stamps = list(stamps_ns)
    if not stamps:
        raise WindowInputError('a setpoint window needs at least one point, got none')
    for i, t in enumerate(stamps):
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 0:
            raise WindowInputError(f'setpoint window stamp {i} is {t!r}; expected an integer '
                                   'number of nanoseconds >= 0')
    stamps = [int(t) for t in stamps]
    for i in range(1, len(stamps)):
        if stamps[i] <= stamps[i - 1]:
            raise WindowInputError(f'setpoint window stamps must increase strictly: point {i} '
                                   f'is at {stamps[i]} ns after {stamps[i - 1]} ns')
    array = np.array(rows, dtype=np.float64)
    if array.shape != (len(stamps), ROW_SIZE):
        raise WindowInputError(f'setpoint window rows have shape {array.shape}; expected '
                               f'({len(stamps)}, {ROW_SIZE}) for {len(stamps)} stamps')
    if not np.all(np.isfinite(array)):
        bad = int(np.argwhere(~np.isfinite(array))[0, 0])
        raise WindowInputError(f'setpoint window point {bad} (at {stamps[bad]} ns) is not '
                               f'finite: {array[bad].tolist()}')
    array.flags.writeable = False
    return stamps, array


def quintic_hermite(row0: np.ndarray, row1: np.ndarray, h_s: float, s: float) -> np.ndarray:
    """
    Interpolate two setpoint rows with the quintic through both positions, velocities, accels.

    :param row0: the row at the start of the interval (layout of :data:`ROW_SIZE`).
    :param row1: the row at its end.
    :param h_s: the interval, s (> 0).
    :param s: time after the start, s, in [0, h_s].
    :return: the interpolated row (position, velocity and acceleration of each channel).
    """
    p0, v0, a0 = row0[0:4], row0[4:8], row0[8:12]
    p1, v1, a1 = row1[0:4], row1[4:8], row1[8:12]
    h2 = h_s * h_s
    # Coefficients c0..c5 of p(s) = sum c_i s^i from the six end conditions.
    c3 = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * h_s - (3.0 * a0 - a1) * h2) / (
        2.0 * h2 * h_s)
    c4 = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * h_s + (3.0 * a0 - 2.0 * a1) * h2) / (
        2.0 * h2 * h2)
    c5 = (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * h_s - (a0 - a1) * h2) / (2.0 * h2 * h2 * h_s)
    c2 = 0.5 * a0
    p = p0 + s * (v0 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    v = v0 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    a = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return np.concatenate((p, v, a))


class SetpointBuffer:
    """Setpoints by integer-ns stamp, filled by windows, sampled at each state's stamp."""

    def __init__(self, control_hz: int) -> None:
        """
        Create an empty buffer.

        :param control_hz: control rate (Hz): the grid whose stamps map to the offline t_k.
        :raises WindowInputError: for a rate that is not a positive integer.
        """
        if isinstance(control_hz, bool) or not isinstance(control_hz, (int, np.integer)) \
                or control_hz <= 0:
            raise WindowInputError(f'control_hz must be a positive integer, got {control_hz!r}')
        self._control_hz = int(control_hz)
        self._t: list[int] = []
        self._rows: list[np.ndarray] = []
        self._cursor = 0
        self._windows = self._points = self._replaced = self._exact = self._interpolated = 0

    def __len__(self) -> int:
        """Return the number of points held (sampled-past points not yet pruned included)."""
        return len(self._t)

    @property
    def start_ns(self) -> int | None:
        """Return the stamp of the first point held, or None when empty."""
        return self._t[0] if self._t else None

    @property
    def end_ns(self) -> int | None:
        """Return the stamp of the last point held, or None when empty."""
        return self._t[-1] if self._t else None

    @property
    def counters(self) -> BufferCounters:
        """Return the counts of windows, points, replaced points and samples."""
        return BufferCounters(self._windows, self._points, self._replaced, self._exact,
                              self._interpolated)

    def ahead_ns(self, t_ns: int) -> int:
        """
        Return how far the buffer reaches beyond a stamp.

        :param t_ns: the stamp, ns.
        :return: end_ns - t_ns (negative when the buffer ended before it; -1 when empty).
        """
        return self._t[-1] - int(t_ns) if self._t else -1

    def insert(self, stamps_ns: Sequence[int], rows) -> int:
        """
        Insert a window: it replaces every point held at or after its first stamp.

        :param stamps_ns: the points' stamps, integer ns, strictly increasing.
        :param rows: the points, shape (len(stamps_ns), ROW_SIZE).
        :return: the number of held points the window replaced.
        :raises WindowInputError: for an empty window, unordered or negative stamps, a wrong
            shape or non-finite values (the buffer is unchanged).
        """
        stamps, array = _check_window(stamps_ns, rows)
        cut = bisect_left(self._t, stamps[0])
        replaced = len(self._t) - cut
        if replaced:
            del self._t[cut:]
            del self._rows[cut:]
            self._cursor = min(self._cursor, max(cut - 1, 0))
        self._t.extend(stamps)
        self._rows.extend(array)
        self._windows += 1
        self._points += len(stamps)
        self._replaced += replaced
        return replaced

    def clear(self) -> None:
        """Drop every point held (the counters stay)."""
        self._t.clear()
        self._rows.clear()
        self._cursor = 0

    def sample(self, t_ns: int) -> SetpointSample:
        """
        Return the setpoint at a stamp: the point there, or the quintic between two points.

        :param t_ns: the stamp, integer ns of sim time.
        :return: the setpoint, with t_s = ``stamp_time_s(t_ns, control_hz)`` (the offline t_k
            for a stamp on the control grid).
        :raises WindowRanOutError: when t_ns is after the last point (or the buffer is empty).
        :raises BeforeWindowError: when t_ns is before the first point held.
        """
        t_ns = int(t_ns)
        times = self._t
        if not times or t_ns > times[-1]:
            last = 'no point' if not times else f'the last point is at {times[-1]} ns'
            raise WindowRanOutError(f'no setpoint for {t_ns} ns: the setpoint window ran out '
                                    f'({last})')
        if t_ns < times[0]:
            raise BeforeWindowError(f'no setpoint for {t_ns} ns: it is before the first point '
                                    f'held ({times[0]} ns); time went back past the buffer')
        i = self._cursor
        if not (i < len(times) and times[i] == t_ns):
            if i + 1 < len(times) and times[i + 1] == t_ns:
                i += 1
            else:
                i = bisect_left(times, t_ns)
        t_s = stamp_time_s(t_ns, self._control_hz)
        if times[i] == t_ns:
            row = self._rows[i]
            self._exact += 1
        else:
            h_ns = times[i] - times[i - 1]
            row = quintic_hermite(self._rows[i - 1], self._rows[i], h_ns / NS_PER_S,
                                  (t_ns - times[i - 1]) / NS_PER_S)
            i -= 1
            self._interpolated += 1
        self._cursor = i
        if i >= PRUNE_AT:
            # Keep one point behind the cursor: a later stamp may interpolate from it.
            del self._t[:i - 1]
            del self._rows[:i - 1]
            self._cursor = 1
        return SetpointSample(t_s, float(row[3]), float(row[7]), float(row[11]),
                              row[0:3], row[4:7], row[8:11])


def sample_row(sample: SetpointSample) -> list[float]:
    """
    Return a setpoint as one row of the window layout.

    :param sample: the setpoint (e.g. from :meth:`SetpointGenerator.sample`).
    :return: [x, y, z, u, vx, vy, vz, du, ax, ay, az, ddu] as Python floats.
    """
    p = sample.position_m.tolist()
    v = sample.velocity_m_s.tolist()
    a = sample.acceleration_m_s2.tolist()
    return [*p, sample.u, *v, sample.du_dt, *a, sample.d2u_dt2]


def row_is_finite(row: Sequence[float]) -> bool:
    """
    Tell whether every value of a row is finite.

    :param row: a window row.
    :return: True when all ROW_SIZE values are finite.
    """
    return all(map(math.isfinite, row))


class WindowSource:
    """The steps ahead of the clock, computed once each and handed out as windows."""

    def __init__(self, generator: SetpointGenerator, control_hz: int, n_steps: int,
                 horizon_steps: int, refill_steps: int) -> None:
        """
        Create the source; nothing is computed before the first :meth:`advance`.

        :param generator: the setpoint generator of the run.
        :param control_hz: control rate, Hz (steps at t_k = k / control_hz).
        :param n_steps: steps of the run; no point is made for k >= n_steps.
        :param horizon_steps: how far ahead of the current step the published points reach.
        :param refill_steps: points per window (at most horizon_steps).
        :raises WindowInputError: for a non-positive count or refill_steps > horizon_steps.
        """
        for name, value in (('control_hz', control_hz), ('n_steps', n_steps),
                            ('horizon_steps', horizon_steps), ('refill_steps', refill_steps)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise WindowInputError(f'{name} must be an integer >= 1, got {value!r}')
        if refill_steps > horizon_steps:
            raise WindowInputError(f'refill_steps ({refill_steps}) must not exceed '
                                   f'horizon_steps ({horizon_steps}): a window is published '
                                   'when refill_steps points are ready within the horizon')
        self._generator = generator
        self._hz = int(control_hz)
        self._period_s = 1.0 / self._hz
        self._n = int(n_steps)
        self._horizon = int(horizon_steps)
        self._refill = int(refill_steps)
        self._next_k = 0        # first step not computed
        self._published_k = 0  # first step not published
        self._pending_t: list[int] = []
        self._pending_rows: list[list[float]] = []
        self._failed_k: int | None = None

    @property
    def published_end_step(self) -> int:
        """Return the first step not published yet (the published points end before it)."""
        return self._published_k

    @property
    def failed_step(self) -> int | None:
        """Return the step whose setpoint was not finite (nothing is published from it on)."""
        return self._failed_k

    def restart(self, k: int) -> None:
        """
        Start again from step k (the clock went back): the next windows begin at k.

        :param k: the step the clock is at now.
        """
        self._next_k = self._published_k = max(0, int(k))
        self._pending_t.clear()
        self._pending_rows.clear()

    def advance(self, k: int) -> list[tuple[list[int], list[list[float]]]]:
        """
        Compute the steps up to k + horizon_steps and return the windows that are complete.

        :param k: the current step (the clock's).
        :return: [(stamps_ns, rows), ...], each of refill_steps points (the last window of the
            run may be shorter), consecutive and in order; empty when none is complete.
        """
        target = min(int(k) + self._horizon, self._n)
        windows = []
        while self._next_k < target and self._failed_k is None:
            j = self._next_k
            row = sample_row(self._generator.sample(step_time_s(j, self._period_s)))
            if not row_is_finite(row):
                self._failed_k = j  # the buffer runs out here: the controller faults
                if self._pending_t:  # the steps before it are still good
                    windows.append((self._pending_t, self._pending_rows))
                    self._published_k = j
                    self._pending_t, self._pending_rows = [], []
                break
            self._pending_t.append(step_stamp_ns(j, self._hz))
            self._pending_rows.append(row)
            self._next_k = j + 1
            if len(self._pending_t) == self._refill or self._next_k == self._n:
                windows.append((self._pending_t, self._pending_rows))
                self._published_k = self._next_k
                self._pending_t, self._pending_rows = [], []
        return windows
