"""
The learned feed-forward in the control loop: lap bookkeeping and the local frame it lives in.

:class:`LapFeedforward` sits between the setpoint and the control law. For control step k
(``k = lap * samples_per_lap + index``) it returns the learned acceleration of that index as a
world vector ``T^T l`` and, after the law ran, stores the local error ``T e`` the controller
measured (e from measured positions, never from simulator truth). When step k is the first of
a new lap, the lap before is learned from (:meth:`LapLearning.finish_lap`). After the last lap
(the settle time at the end of a run) the last lap is learned from once, and nothing more is
applied or recorded.

The frame T is this object's own :class:`~sr4c_contour.core.geometry.local_frame.LocalFrameTracker`
on the reference's path derivatives: the error is recorded and the feed-forward applied in the
same frame, whatever frame the law uses. On planar paths (fixed binormal) the frame has no
history; on a non-planar path it is the sign-continuous Frenet frame, the same at every lap.
"""

from typing import Optional

import numpy as np

from sr4c_contour.core.control.learning import LapLearning, LapSummary
from sr4c_contour.core.geometry.local_frame import LocalFrameTracker


class LapFeedforward:
    """
    Learned feed-forward over ``laps`` laps of ``learning.samples_per_lap`` control steps.

    :param learning: the learning state (its path key decides when it resets).
    :param laps: number of laps of the run.
    :param plane_normal: path plane normal (fixed binormal), or None for the Frenet frame.
    """

    def __init__(self, learning: LapLearning, laps: int,
                 plane_normal: Optional[np.ndarray] = None) -> None:
        """Start before the first lap."""
        self.learning = learning
        self.laps = int(laps)
        self._tracker = LocalFrameTracker(plane_normal)
        self._lap = 0
        self._frame = None
        self._index: Optional[int] = None
        self.summaries: list[LapSummary] = []

    def _locate(self, k: int) -> Optional[tuple[int, int]]:
        lap, index = divmod(int(k), self.learning.samples_per_lap)
        if k < 0 or lap >= self.laps:
            return None
        return lap, index

    def before_step(self, k: int, path_derivatives: np.ndarray) -> Optional[np.ndarray]:
        """
        Return the learned acceleration for step k (world, m/s^2), or None after the last lap.

        :param k: control step of the run.
        :param path_derivatives: rows r', r'', r''' of the path at the setpoint.
        :return: ``T^T l`` (3,), or None.
        """
        where = self._locate(k)
        self._index = None
        if where is None:
            if k >= 0:
                self._advance(self.laps)    # learn from the last lap once, then hold
            return None
        lap, index = where
        self._advance(lap)
        r1, r2, r3 = path_derivatives
        self._frame = self._tracker.update(r1, r2, r3)
        self._index = index
        return self._frame.to_world(self.learning.feedforward(index))

    def _advance(self, lap: int) -> None:
        while self._lap < lap:
            summary = self.learning.finish_lap()
            if summary is not None:
                self.summaries.append(summary)
            self._lap += 1

    def after_step(self, tracking_error_m: np.ndarray) -> None:
        """
        Record the tracking error the controller measured at the step of :meth:`before_step`.

        :param tracking_error_m: e = X - X_d (3,), world, m (from measured positions).
        """
        if self._index is not None:
            self.learning.record(self._index, self._frame.to_local(tracking_error_m))
