"""
Model-based joint observer: position, velocity and a disturbance per joint, from measured q.

Model: the controller's rigid-body model driven by the torque it believes was applied over the
last control period (its own earlier command, delayed by the assumed drive delay and limited),
plus an unknown disturbance acceleration ``w`` per joint, held constant between updates::

    q'' = ABA(q, v, u) + w,        disturbance torque d = M(q) w

Discrete model over one period dt with the acceleration held (per joint, state q, v, w)::

    A = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],   y = q (the encoder)

Estimator (predict, then correct with the new measurement; "current" form, so the estimate
at step k already uses q_k)::

    predicted:  q- = q + dt v + dt^2/2 a,  v- = v + dt a,  w- = w,   a = ABA(q, v, u) + w
    corrected:  x = x- + L (q_k - q-)

The correction in (q, v, w) is the same linear one for every joint: with M constant and the
model exact the estimation error obeys ``e+ = (I - L C) A e`` per joint, decoupled (the
disturbance enters as an acceleration, so M^-1 never mixes the joints in the error dynamics).
:func:`observer_gain` places the three eigenvalues of ``(I - L C) A`` (Ackermann's formula
for the pair (A, C A)); the default puts all three at ``z = exp(-2 pi f dt)``, the
discrete image of a triple pole at ``-2 pi f``.

What it is for: the velocity estimate has no filter lag (the model predicts it), and the
disturbance torque estimate ``d = M w`` is what friction, model error and load do beyond the
model: fed back as ``-d`` it makes a disturbance observer (DOB). The caller passes as ``u``
the applied torque *minus* any friction feed-forward it contained, so ``d`` estimates only
what the feed-forward left (no double compensation).
"""

import math
from typing import Optional, Sequence

import numpy as np

from sr4c_contour.core.control.task_space import mass_matrix
from sr4c_contour.core.control.validation import as_array, ControlError
from sr4c_contour.core.robot.model import RobotModel


class ObserverError(ControlError):
    """An observer parameter or input is invalid."""


def observer_transition(dt_s: float) -> np.ndarray:
    """
    Return the per-joint transition matrix A of (q, v, w) over one period.

    :param dt_s: period, s.
    :return: (3, 3).
    """
    return np.array([[1.0, dt_s, 0.5 * dt_s * dt_s], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])


def observer_gain(dt_s: float, poles_z: Sequence[complex]) -> np.ndarray:
    """
    Return the correction gain L (3,) that places the eigenvalues of ``(I - L C) A``.

    Ackermann's formula on the pair (A, C A): ``L = phi(A) O^-1 [0, 0, 1]^T`` with
    ``O = [C A; C A^2; C A^3]`` and ``phi(z) = prod (z - p_i)``.

    :param dt_s: period, s, > 0.
    :param poles_z: three discrete poles inside the unit circle (complex ones in pairs).
    :return: L = (l_q, l_v, l_w): dimensionless, 1/s, 1/s^2.
    :raises ObserverError: for a period that is not positive, or not three stable poles.
    """
    if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0.0):
        raise ObserverError(f'dt_s must be a positive period, got {dt_s!r}')
    poles = np.asarray(poles_z, dtype=complex)
    if poles.shape != (3,) or not np.all(np.abs(poles) < 1.0):
        raise ObserverError(f'the observer needs 3 poles inside the unit circle, got '
                            f'{list(poles_z)!r}')
    a = observer_transition(dt_s)
    c = np.array([[1.0, 0.0, 0.0]])
    observability = np.vstack([c @ np.linalg.matrix_power(a, k) for k in (1, 2, 3)])
    coefficients = np.real(np.poly(poles))  # z^3 + c1 z^2 + c2 z + c3
    phi = sum(coefficient * np.linalg.matrix_power(a, 3 - k)
              for k, coefficient in enumerate(coefficients))
    return phi @ np.linalg.solve(observability, np.array([0.0, 0.0, 1.0]))


class JointObserver:
    """
    Per-joint observer of position, velocity and disturbance (see the module docstring).

    The joint count is the model's (``nv``). Its correction gain is placed here (all three
    poles at one bandwidth); :class:`~sr4c_contour.core.control.kalman.KalmanObserver` is the
    same observer with the gains a Kalman filter weighs against the noise, one per joint.

    :param model: the controller's own robot model.
    :param dt_s: control period, s.
    :param bandwidth_hz: all three poles at ``-2 pi f`` (discrete ``exp(-2 pi f dt)``).
    :param q0: first measured position (one per joint), rad; the arm is taken at rest.
    :raises ObserverError: on a bad period or bandwidth.
    """

    def __init__(self, model: RobotModel, dt_s: float, bandwidth_hz: float,
                 q0: np.ndarray) -> None:
        """Place the poles and start at rest at q0."""
        if not (isinstance(bandwidth_hz, (int, float)) and math.isfinite(bandwidth_hz)
                and bandwidth_hz > 0.0):
            raise ObserverError(f'bandwidth_hz must be > 0, got {bandwidth_hz!r}')
        pole = math.exp(-2.0 * math.pi * bandwidth_hz * dt_s)
        self.bandwidth_hz = float(bandwidth_hz)
        self._start(model, dt_s, observer_gain(dt_s, (pole, pole, pole)), q0)

    def _start(self, model: RobotModel, dt_s: float, gain: np.ndarray,
               q0: np.ndarray) -> None:
        """
        Take the correction gain, (3,) for every joint or (joints, 3) one row per joint.

        :param model: the controller's own robot model.
        :param dt_s: control period, s.
        :param gain: L = (l_q, l_v, l_w), dimensionless, 1/s, 1/s^2.
        :param q0: first measured position, rad.
        """
        self.model = model
        self.dt_s = float(dt_s)
        self.joints = int(model.model.nv)
        self.gain = np.array(gain, dtype=float)
        # Per-joint gains as columns (each an array over the joints), a shared one as floats:
        # the same products either way.
        self._gain_columns = (tuple(self.gain.tolist()) if self.gain.ndim == 1
                              else tuple(np.ascontiguousarray(self.gain.T)))
        self.reset(q0)

    def set_joint_gain(self, joint: int, gain: np.ndarray) -> None:
        """
        Give one joint another correction gain; its estimates go on from where they are.

        :param joint: index of the joint.
        :param gain: L (3,) of that joint (e.g. :func:`observer_gain` of slower poles).
        """
        gains = (np.tile(self.gain, (self.joints, 1)) if self.gain.ndim == 1
                 else self.gain.copy())
        gains[joint] = np.asarray(gain, dtype=float)
        self.gain = gains
        self._gain_columns = tuple(np.ascontiguousarray(gains.T))

    def reset(self, q0: np.ndarray, v0: Optional[np.ndarray] = None) -> None:
        """
        Restart at (q0, v0) with no disturbance.

        :param q0: position (one per joint), rad.
        :param v0: velocity, rad/s (default zero).
        """
        n = self.joints
        self._q = as_array(q0, (n,), 'q0').copy()
        self._v = np.zeros(n) if v0 is None else as_array(v0, (n,), 'v0').copy()
        self._w = np.zeros(n)
        self._d = np.zeros(n)

    @property
    def position_rad(self) -> np.ndarray:
        """Return the position estimate, rad."""
        return self._q.copy()

    @property
    def velocity_rad_s(self) -> np.ndarray:
        """Return the velocity estimate, rad/s."""
        return self._v.copy()

    @property
    def disturbance_acceleration_rad_s2(self) -> np.ndarray:
        """Return w, the disturbance as a joint acceleration, rad/s^2."""
        return self._w.copy()

    @property
    def disturbance_nm(self) -> np.ndarray:
        """Return d = M(q) w, the disturbance torque estimate, N m."""
        return self._d.copy()

    def update(self, q_measured: np.ndarray, tau_input_nm: np.ndarray) -> np.ndarray:
        """
        Predict over the last period under ``tau_input_nm`` and correct with the measurement.

        :param q_measured: the new measured position (one per joint), rad.
        :param tau_input_nm: the torque applied over the period that just ended, minus any
            friction feed-forward in it, N m.
        :return: the velocity estimate, rad/s (a copy).
        :raises ControllerInputError: on a malformed input.
        """
        y = as_array(q_measured, (self.joints,), 'q_measured')
        u = as_array(tau_input_nm, (self.joints,), 'tau_input_nm')
        dt = self.dt_s
        a = self.model.forward_dynamics(self._q, self._v, u) + self._w
        q_predicted = self._q + dt * self._v + (0.5 * dt * dt) * a
        v_predicted = self._v + dt * a
        innovation = y - q_predicted
        l_q, l_v, l_w = self._gain_columns
        self._q = q_predicted + l_q * innovation
        self._v = v_predicted + l_v * innovation
        self._w = self._w + l_w * innovation
        self._d = mass_matrix(self.model, self._q) @ self._w
        return self._v.copy()
