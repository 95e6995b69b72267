"""
A steady-state Kalman filter per joint: the observer's gains weighed against the noise.

:class:`~sr4c_contour.core.control.observer.JointObserver` places the three poles of its
per-joint estimator of (q, v, w) by hand; here the same estimator gets the gain of the
steady-state Kalman filter for the same model, so that how fast it follows the disturbance is
set by how noisy the encoder is against how fast the disturbance moves. State, model and
update are the observer's (it is reused, not duplicated); only the gain differs, one per joint.

Model per joint, continuous in time: ``q' = v``, ``v' = a_model + w``, ``w' = xi`` with ``xi``
white of spectral density ``S`` ((rad/s^2)^2 per Hz, i.e. rad^2/s^5): the disturbance
acceleration is a random walk (Wiener process). Over one period dt, with the model acceleration
held, this is exactly the observer's ``A`` (:func:`~sr4c_contour.core.control.observer.
observer_transition`) and a process noise of covariance (:func:`random_walk_covariance`)::

    Q = S [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]

(``integral_0^dt e^{A t} G G^T e^{A^T t} dt`` with ``G = (0, 0, 1)``). The measurement is the
encoder, ``y = q + e`` with ``var e = sigma^2 + s^2 / 12``: the noise the controller is told
(``sigma``) and the quantisation of an encoder step ``s`` taken as uniform and independent of
the noise (the noise in front of the counter dithers it). The disturbance spectral density
comes from a torque: a disturbance torque that wanders as a random walk of ``sigma_d`` N m per
square root of a second is ``S_i = (sigma_d / M_ii)^2`` on joint i, with the diagonal of the
controller's mass matrix at the start (the filter is linear time-invariant per joint, as the
observer is).

Gain: the filter's prior covariance P- solves the discrete algebraic Riccati equation
``P- = A P- A^T - A P- C^T (C P- C^T + R)^-1 C P- A^T + Q`` (scipy's
:func:`scipy.linalg.solve_discrete_are` on the dual pair ``(A^T, C^T)``); the correction of the
observer's "current" form (predict, then correct with the new reading) is
``L = P- C^T / (C P- C^T + R)``, the posterior covariance ``P+ = (I - L C) P-``. The filter is
then the observer with ``L`` per joint; its error ``e+ = (I - L C)(A e + noise) - L e_y`` has
covariance ``P+`` when the model holds (``test/core/control/test_kalman.py`` simulates it).
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy import linalg

from sr4c_contour.core.control.observer import JointObserver, observer_transition, ObserverError
from sr4c_contour.core.control.task_space import mass_matrix
from sr4c_contour.core.control.validation import as_array
from sr4c_contour.core.robot.model import RobotModel

_C = np.array([[1.0, 0.0, 0.0]])


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise ObserverError(f'{name} must be a number, got {value!r}')
    value = float(value)
    if not (math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)):
        relation = '>= 0' if allow_zero else '> 0'
        raise ObserverError(f'{name} must be finite and {relation}, got {value!r}')
    return value


def random_walk_covariance(dt_s: float, spectral_density: float) -> np.ndarray:
    """
    Return the process noise covariance Q of (q, v, w) over one period (module docstring).

    :param dt_s: period, s, > 0.
    :param spectral_density: S of the disturbance acceleration's white rate, rad^2/s^5, >= 0.
    :return: (3, 3).
    :raises ObserverError: on a period that is not positive or a negative density.
    """
    dt = _positive('dt_s', dt_s)
    s = _positive('spectral_density', spectral_density, allow_zero=True)
    return s * np.array([[dt**5 / 20.0, dt**4 / 8.0, dt**3 / 6.0],
                         [dt**4 / 8.0, dt**3 / 3.0, dt**2 / 2.0],
                         [dt**3 / 6.0, dt**2 / 2.0, dt]])


def measurement_variance(noise_std_rad: float, encoder_step_rad: float) -> float:
    """
    Return the variance of an encoder reading's error: ``sigma^2 + s^2 / 12``.

    :param noise_std_rad: standard deviation of the noise in front of the counter, rad, >= 0.
    :param encoder_step_rad: one count, rad, >= 0 (0: not quantised).
    :return: rad^2, > 0.
    :raises ObserverError: on a negative value, or when both are zero (a noiseless reading
        has no steady-state Kalman filter: its gain would take the reading as the truth).
    """
    sigma = _positive('noise_std_rad', noise_std_rad, allow_zero=True)
    step = _positive('encoder_step_rad', encoder_step_rad, allow_zero=True)
    variance = sigma * sigma + step * step / 12.0
    if not variance > 0.0:
        raise ObserverError('the Kalman filter needs a measurement noise or an encoder step > 0')
    return variance


@dataclass(frozen=True, eq=False)
class KalmanDesign:
    """
    The steady-state Kalman filter of one joint.

    :param gain: L (3,), the observer's correction of (q, v, w) per rad of innovation.
    :param prior_covariance: P- (3, 3), the error covariance before the correction.
    :param posterior_covariance: P+ (3, 3), after it (the estimate's error covariance).
    :param poles_z: the eigenvalues of ``(I - L C) A`` (3,), complex.
    """

    gain: np.ndarray
    prior_covariance: np.ndarray
    posterior_covariance: np.ndarray
    poles_z: np.ndarray

    def poles_hz(self, dt_s: float) -> np.ndarray:
        """
        Return the magnitudes of the equivalent continuous poles, ``|ln z| / (2 pi dt)``.

        :param dt_s: the period the design was made for, s.
        :return: (3,), Hz, ascending (inf for a pole at z = 0).
        """
        with np.errstate(divide='ignore'):
            return np.sort(np.abs(np.log(self.poles_z.astype(complex))) / (2.0 * math.pi * dt_s))


def steady_state_kalman(dt_s: float, spectral_density: float,
                        variance_rad2: float) -> KalmanDesign:
    """
    Return the steady-state Kalman filter of one joint's (q, v, w) model.

    :param dt_s: control period, s, > 0.
    :param spectral_density: S of the disturbance acceleration's rate, rad^2/s^5, > 0.
    :param variance_rad2: variance of the encoder reading's error, rad^2, > 0.
    :return: the gain, both covariances and the poles.
    :raises ObserverError: on a value that is not positive.
    """
    _positive('spectral_density', spectral_density)
    r = _positive('variance_rad2', variance_rad2)
    a = observer_transition(_positive('dt_s', dt_s))
    q = random_walk_covariance(dt_s, spectral_density)
    # The DARE is homogeneous in (P, Q, R): solved for R = 1 and scaled back. With R itself
    # (~1e-12 rad^2) scipy's residual is ~5e-9 of P; normalised it is at rounding (~1e-14,
    # the same as the fixed point of the filter's own recursion, test_kalman.py).
    prior = r * linalg.solve_discrete_are(a.T, _C.T, q / r, np.ones((1, 1)))
    prior = 0.5 * (prior + prior.T)
    gain = prior[:, 0] / (prior[0, 0] + r)
    correction = np.eye(3) - np.outer(gain, _C[0])
    posterior = correction @ prior
    posterior = 0.5 * (posterior + posterior.T)
    return KalmanDesign(gain=gain, prior_covariance=prior, posterior_covariance=posterior,
                        poles_z=np.linalg.eigvals(correction @ a))


class KalmanObserver(JointObserver):
    """
    The joint observer with steady-state Kalman gains, one per joint (module docstring).

    :param model: the controller's own robot model.
    :param dt_s: control period, s.
    :param q0: first measured position (one per joint), rad; the arm is taken at rest.
    :param noise_std_rad: the encoder noise the controller is told, rad, >= 0.
    :param encoder_step_rad: one encoder count at the joint, rad, >= 0.
    :param disturbance_noise_nm: sigma_d of the disturbance torque's random walk,
        N m / sqrt(s), > 0.
    :raises ObserverError: on a value out of range.
    """

    def __init__(self, model: RobotModel, dt_s: float, q0: np.ndarray, *,
                 noise_std_rad: float, encoder_step_rad: float,
                 disturbance_noise_nm: float) -> None:
        """Design one filter per joint at the mass matrix of q0 and start at rest there."""
        sigma_d = _positive('disturbance_noise_nm', disturbance_noise_nm)
        variance = measurement_variance(noise_std_rad, encoder_step_rad)
        q0 = as_array(q0, (int(model.model.nv),), 'q0')
        inertia = np.diag(mass_matrix(model, q0))
        self.designs = tuple(steady_state_kalman(dt_s, (sigma_d / m) ** 2, variance)
                             for m in inertia)
        self.measurement_variance_rad2 = variance
        self.disturbance_noise_nm = sigma_d
        self._start(model, dt_s, np.array([design.gain for design in self.designs]), q0)
