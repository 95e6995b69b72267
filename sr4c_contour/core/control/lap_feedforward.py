"""
The learned feed-forward in the control loop: lap bookkeeping and the local frame it lives in.

:class:`LapFeedforward` sits between the setpoint and the control law. It finds the laps from
the setpoint itself: a lap starts where the desired path parameter jumps back from the end of
the closed path to its start (:mod:`sr4c_contour.core.geometry.laps`), so the controller needs
no time-law settings. The first lap is only recorded and fixes the number of control steps per
lap; at each restart the lap before is learned from (:meth:`LapLearning.finish_lap`). For
step ``index`` of a later lap it returns the learned acceleration ``T^T l[index]`` (world) and,
after the law ran, stores the local error ``T e`` the controller measured (e from measured
positions, never from simulator truth). Steps beyond the first lap's length (the settle time
after the last lap) get nothing and teach nothing.

The frame T is this object's own
:class:`~sr4c_contour.core.geometry.local_frame_tracker.LocalFrameTracker` on the reference's path
derivatives: the error is recorded and the feed-forward applied in the same frame, whatever
frame the law uses. On planar paths (fixed binormal) the frame has no history; on a non-planar
path it is the sign-continuous Frenet frame, the same at every lap.
"""

from typing import Optional

import numpy as np

from sr4c_contour.core.control.lap_learning import LapLearning, LapSummary
from sr4c_contour.core.control.learning import (
    LearningError, LearningGains, LoopModel, scipy_signal)
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker


class LapFeedforward:
    """
    Learned feed-forward over the laps of a closed path, indexed by control step in the lap.

    :param gains: the learning gains.
    :param model: the loop model the learning inverts.
    :param period_s: control period, s.
    :param u_span: u_end - u_start of the path (a drop of more than half of it is a restart).
    :param plane_normal: path plane normal (fixed binormal), or None for the Frenet frame.
    """

    def __init__(self, gains: LearningGains, model: LoopModel, period_s: float,
                 u_span: float = 1.0, plane_normal: Optional[np.ndarray] = None) -> None:
        """Start before the first lap."""
        if not u_span > 0.0:
            raise LearningError(f'u_span must be positive, got {u_span!r}')
        scipy_signal()  # the Q-filter's module: imported now, not in the step ending lap 1
        self.gains = gains
        self.model = model
        self.period_s = float(period_s)
        self._restart_drop = 0.5 * float(u_span)
        self._plane_normal = plane_normal
        self.learning: Optional[LapLearning] = None
        self.summaries: list[LapSummary] = []
        self.reset()

    def reset(self) -> None:
        """Forget everything learned (a new path): the next step starts a first lap."""
        self._tracker = LocalFrameTracker(self._plane_normal)
        self.learning = None
        self.summaries = []
        self._first_lap: dict[int, np.ndarray] = {}
        self._lap_start: Optional[int] = None
        self._previous_u: Optional[float] = None
        self._frame = None
        self._index: Optional[int] = None
        self.laps_started = 0

    def _restart(self, k: int) -> None:
        if self.learning is None:
            length = k - self._lap_start
            try:
                self.learning = LapLearning(length, self.period_s, self.gains, self.model)
            except LearningError:
                self._first_lap = {}      # too short to be a lap: start again from here
                self._lap_start = k
                return
            kept = [index for index in self._first_lap if 0 <= index < length]
            if kept:
                self.learning.record_many(kept, [self._first_lap[index] for index in kept])
            self._first_lap = {}
        summary = self.learning.finish_lap()
        if summary is not None:
            self.summaries.append(summary)
        self._lap_start = k
        self.laps_started += 1

    def before_step(self, k: int, path_u: float,
                    path_derivatives: np.ndarray) -> Optional[np.ndarray]:
        """
        Return the learned acceleration for control step k (world, m/s^2), or None.

        :param k: control step of the run (from the setpoint's time).
        :param path_u: the setpoint's path parameter.
        :param path_derivatives: rows r', r'', r''' of the path at the setpoint.
        :return: ``T^T l`` (3,) on a lap after the first, None otherwise.
        """
        k = int(k)
        if self._lap_start is None:
            self._lap_start = k
            self.laps_started = 1
        elif self._previous_u is not None and path_u < self._previous_u - self._restart_drop:
            self._restart(k)
        self._previous_u = float(path_u)
        r1, r2, r3 = path_derivatives
        self._frame = self._tracker.update(r1, r2, r3)
        index = k - self._lap_start
        self._index = None
        if self.learning is None:
            self._index = index
            return None
        if not 0 <= index < self.learning.samples_per_lap:
            return None
        self._index = index
        return self._frame.to_world(self.learning.feedforward(index))

    def after_step(self, tracking_error_m: np.ndarray) -> None:
        """
        Record the tracking error the controller measured at the step of :meth:`before_step`.

        :param tracking_error_m: e = X - X_d (3,), world, m (from measured positions).
        """
        if self._index is None:
            return
        eps = self._frame.to_local(tracking_error_m)
        if self.learning is None:
            self._first_lap[self._index] = eps
        else:
            self.learning.record(self._index, eps)
