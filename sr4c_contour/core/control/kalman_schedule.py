"""
A time-varying Kalman filter per joint: the gain from the covariance recursion, not its limit.

:class:`~sr4c_contour.core.control.kalman.KalmanObserver` uses one gain per joint, the
steady-state one for a disturbance that wanders as a random walk of ``sigma_d`` N m per square
root of a second at all times. The reversals of a joint break that assumption, and the
controller knows where they are: its friction changes sign there, much faster than it wanders
while the joint slides. While the *desired* joint velocity (the setpoint ahead, which the
feed-forward already computes) is below ``controller.kalman.reversal_speed_rad_s`` the
disturbance's random walk is ``sigma_r`` (``controller.kalman.reversal_noise_nm``) instead of
``sigma_d``. A joint reversing with acceleration ``a`` is in that window for ``2 v_r / a``
around its reversal, so the filter is made faster before the friction steps, and slower than
one steady-state filter elsewhere. The recursion starts from the steady-state posterior of
``sigma_d`` (a larger start covariance on the disturbance, tried, made the identified run's
start worse: bench/RESULTS.md, 2026-12-24, the time-varying Kalman gain).

Per joint and period, with the observer's ``A``, ``C = (1, 0, 0)``, ``R`` the reading's
variance and ``Q_k`` the process noise of this period
(:func:`~sr4c_contour.core.control.kalman.random_walk_covariance` of ``sigma_k``)::

    P-_k = A P+_{k-1} A^T + Q_k,   L_k = P-_k C^T / (C P-_k C^T + R),   P+_k = (I - L_k C) P-_k

(:func:`riccati_step`), the Kalman filter of a linear model with time-varying process noise:
``P+_k`` is the covariance of its estimation error when the model holds
(``test/core/control/test_kalman_schedule.py`` simulates it), and with ``Q_k`` constant the
recursion converges to the steady-state filter of scipy's DARE. The estimator itself is the
observer's (:meth:`~sr4c_contour.core.control.observer.JointObserver.update`) with ``L_k``.
"""

import numpy as np

from sr4c_contour.core.control.kalman import (
    _positive, KalmanObserver, random_walk_covariance)
from sr4c_contour.core.control.observer import observer_transition
from sr4c_contour.core.control.validation import as_array
from sr4c_contour.core.robot.model import RobotModel


def riccati_step(posterior: np.ndarray, transition: np.ndarray, process_noise: np.ndarray,
                 variance_rad2: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return one period of the Kalman filter's covariance, every joint at once.

    :param posterior: P+ of the last period, (joints, 3, 3).
    :param transition: A (3, 3).
    :param process_noise: Q of this period, (joints, 3, 3).
    :param variance_rad2: R, the reading's variance, rad^2.
    :return: the gains L (joints, 3) and the new posterior P+ (joints, 3, 3).
    """
    prior = transition @ posterior @ transition.T + process_noise
    gain = prior[:, :, 0] / (prior[:, 0, 0] + variance_rad2)[:, None]
    new_posterior = prior - gain[:, :, None] * prior[:, None, 0, :]
    return gain, 0.5 * (new_posterior + np.swapaxes(new_posterior, 1, 2))


class ScheduledKalmanObserver(KalmanObserver):
    """
    The Kalman observer whose gain follows the covariance recursion (module docstring).

    :param model: the controller's own robot model.
    :param dt_s: control period, s.
    :param q0: first measured position (one per joint), rad; the arm is taken at rest.
    :param noise_std_rad: the encoder noise the controller is told, rad, >= 0.
    :param encoder_step_rad: one encoder count at the joint, rad, >= 0.
    :param disturbance_noise_nm: sigma_d away from reversals, N m / sqrt(s), > 0.
    :param reversal_noise_nm: sigma_r while a joint's desired speed is below
        ``reversal_speed_rad_s``, N m / sqrt(s), >= 0 (0: sigma_d there too).
    :param reversal_speed_rad_s: v_r, rad/s, > 0.
    :raises ObserverError: on a value out of range.
    """

    scheduled = True

    def __init__(self, model: RobotModel, dt_s: float, q0: np.ndarray, *,
                 noise_std_rad: float, encoder_step_rad: float, disturbance_noise_nm: float,
                 reversal_noise_nm: float, reversal_speed_rad_s: float) -> None:
        """Design the steady-state filters, then start the recursion from their posterior."""
        super().__init__(model, dt_s, q0, noise_std_rad=noise_std_rad,
                         encoder_step_rad=encoder_step_rad,
                         disturbance_noise_nm=disturbance_noise_nm)
        sigma_r = _positive('reversal_noise_nm', reversal_noise_nm, allow_zero=True)
        self.reversal_speed_rad_s = _positive('reversal_speed_rad_s', reversal_speed_rad_s)
        self.reversal_noise_nm = sigma_r if sigma_r > 0.0 else self.disturbance_noise_nm
        inertia = self.inertia_kg_m2
        self._transition = observer_transition(self.dt_s)
        self._noise = tuple(
            np.array([random_walk_covariance(self.dt_s, (sigma / m) ** 2) for m in inertia])
            for sigma in (self.disturbance_noise_nm, self.reversal_noise_nm))
        self.posterior = np.array([design.posterior_covariance for design in self.designs])
        self.near_reversal = np.zeros(self.joints, dtype=bool)

    def schedule(self, desired_velocity_rad_s: np.ndarray) -> None:
        """
        Take the desired joint velocity ahead: below v_r a joint's next periods use sigma_r.

        :param desired_velocity_rad_s: (joints,), rad/s.
        """
        v = as_array(desired_velocity_rad_s, (self.joints,), 'desired_velocity_rad_s')
        self.near_reversal = np.abs(v) < self.reversal_speed_rad_s

    def update(self, q_measured: np.ndarray, tau_input_nm: np.ndarray) -> np.ndarray:
        """
        Advance the covariance one period, then predict and correct with its gain.

        :param q_measured: the new measured position (one per joint), rad.
        :param tau_input_nm: the torque applied over the last period minus any feed-forward.
        :return: the velocity estimate, rad/s (a copy).
        """
        base, reversal = self._noise
        noise = np.where(self.near_reversal[:, None, None], reversal, base)
        gain, self.posterior = riccati_step(self.posterior, self._transition, noise,
                                            self.measurement_variance_rad2)
        self.gain = gain
        self._gain_columns = tuple(np.ascontiguousarray(gain.T))
        return super().update(q_measured, tau_input_nm)
