"""
The learned feed-forward of one closed path, lap by lap: :class:`LapLearning` keeps it.

One value per control step of a lap; the error the controller measured during a lap updates it
between laps with :func:`~sr4c_contour.core.control.learning.learning_update` (the law of the
learning, its Q-filter and loop model are :mod:`sr4c_contour.core.control.learning`);
:class:`LapSummary` says what each finished lap did.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from sr4c_contour.core.control.learning import (
    learning_update, LearningError, LearningGains, LoopModel, q_filter_coefficients)


@dataclass(frozen=True)
class LapSummary:
    """What one finished lap did: its error and the feed-forward it leaves for the next."""

    lap: int
    eps_rms_m: float
    eps_max_m: float
    feedforward_rms_m_s2: float


class LapLearning:
    """
    The learned feed-forward of one path: one value per control step of a lap, kept per lap.

    The caller gives every step its index within the lap (:meth:`feedforward`, :meth:`record`)
    and calls :meth:`finish_lap` between laps; a lap that missed samples is not learned from.
    :meth:`use_path` forgets everything when the path changes (the learned signal belongs to
    one path and one time law).

    :param samples_per_lap: control steps per lap.
    :param period_s: control period, s.
    :param gains: the learning gains.
    :param model: the loop model.
    """

    def __init__(self, samples_per_lap: int, period_s: float, gains: LearningGains,
                 model: LoopModel) -> None:
        """Start with a zero feed-forward."""
        if isinstance(samples_per_lap, bool) or not isinstance(samples_per_lap, int) or \
                samples_per_lap < 8:
            raise LearningError(f'samples_per_lap must be an integer >= 8, got '
                                f'{samples_per_lap!r}')
        if not (isinstance(period_s, (int, float)) and math.isfinite(period_s)
                and period_s > 0.0):
            raise LearningError(f'period_s must be a positive number, got {period_s!r}')
        if not isinstance(gains, LearningGains) or not isinstance(model, LoopModel):
            raise LearningError('gains must be LearningGains and model a LoopModel, got '
                                f'{type(gains).__name__} and {type(model).__name__}')
        q_filter_coefficients(gains, float(period_s))
        self.samples_per_lap = samples_per_lap
        self.period_s = float(period_s)
        self.gains = gains
        self.model = model
        self._path_key: Optional[str] = None
        self.reset()

    def reset(self) -> None:
        """Forget the learned feed-forward and the current lap's record."""
        n = self.samples_per_lap
        self._learned = np.zeros((n, 3))
        self._eps = np.zeros((n, 3))
        self._seen = np.zeros(n, dtype=bool)
        self._laps = 0

    def use_path(self, key: str) -> bool:
        """
        Tie the learning to a path; forget everything if it is a different one.

        :param key: an identifier of the path and time law (e.g. a hash of the definition).
        :return: True when the learning was reset.
        """
        if key == self._path_key:
            return False
        self._path_key = key
        self.reset()
        return True

    @property
    def laps_learned(self) -> int:
        """Return how many laps have updated the feed-forward."""
        return self._laps

    @property
    def learned_m_s2(self) -> np.ndarray:
        """Return a copy of the feed-forward of the current lap, (samples_per_lap, 3)."""
        return self._learned.copy()

    def _index(self, index: int) -> int:
        if not 0 <= index < self.samples_per_lap:
            raise LearningError(f'lap index {index!r} is outside 0..{self.samples_per_lap - 1}')
        return index

    def feedforward(self, index: int) -> np.ndarray:
        """
        Return the learned feed-forward of one step of the lap (b, n, t components).

        :param index: step within the lap.
        :return: (3,) m/s^2, a copy.
        :raises LearningError: for an index outside the lap.
        """
        return self._learned[self._index(index)].copy()

    def record(self, index: int, eps_local_m: np.ndarray) -> None:
        """
        Store the local error the controller measured at one step of the lap.

        :param index: step within the lap.
        :param eps_local_m: (eps_b, eps_n, eps_t), m.
        :raises LearningError: for an index outside the lap or a non-finite error.
        """
        eps = np.asarray(eps_local_m, dtype=float)
        if eps.shape != (3,) or not np.all(np.isfinite(eps)):
            raise LearningError(f'eps_local_m must be 3 finite values, got {eps_local_m!r}')
        i = self._index(index)
        self._eps[i] = eps
        self._seen[i] = True

    def record_many(self, indices, eps_local_m) -> None:
        """
        Store the local errors of many steps of the lap at once (what :meth:`record` does each).

        One check for all of them: the first lap, recorded before its length was known, is
        stored in the control step that ends it, and one call per step made that step about
        ten times longer than the later lap ends.

        :param indices: steps within the lap, (m,) integers.
        :param eps_local_m: their (eps_b, eps_n, eps_t), (m, 3), m.
        :raises LearningError: for an index outside the lap or a non-finite error (then
            nothing is stored).
        """
        eps = np.asarray(eps_local_m, dtype=float)
        index = np.asarray(indices)
        if eps.ndim != 2 or eps.shape[1:] != (3,) or index.shape != eps.shape[:1] \
                or not np.all(np.isfinite(eps)):
            raise LearningError(f'eps_local_m must be {index.shape[:1] + (3,)} finite values, '
                                f'got shape {eps.shape}')
        if index.size and (index.dtype.kind not in 'iu' or index.min() < 0
                           or index.max() >= self.samples_per_lap):
            raise LearningError(f'lap indices must be integers in 0..{self.samples_per_lap - 1}')
        self._eps[index] = eps
        self._seen[index] = True

    def finish_lap(self) -> Optional[LapSummary]:
        """
        Update the feed-forward from the lap just recorded and start a new record.

        :return: the lap's summary, or None when the lap missed samples (nothing learned).
        """
        complete = bool(self._seen.all())
        summary = None
        if complete:
            eps = self._eps
            self._learned = learning_update(self._learned, eps, self.period_s, self.gains,
                                            self.model)
            self._laps += 1
            summary = LapSummary(
                self._laps, float(np.sqrt(np.mean(np.sum(eps ** 2, axis=1)))),
                float(np.max(np.linalg.norm(eps, axis=1))),
                float(np.sqrt(np.mean(np.sum(self._learned ** 2, axis=1)))))
        self._eps = np.zeros((self.samples_per_lap, 3))
        self._seen[:] = False
        return summary
